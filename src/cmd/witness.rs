//! `aureole study e1|e2|e3|e4|e5|e6`: the belief layer's witnesses (paper §29.1-29.2): the
//! atlas witnesses E1/E2, the closed forms E3/E5, and the Monte Carlo checks E4/E6.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::figures::{self, Series};

/// Output directory of a witness study.
#[derive(clap::Args)]
pub struct WitnessArgs {
    /// Output directory (default studies/<study>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
}

fn prepare(a: &WitnessArgs, name: &str) -> Result<PathBuf> {
    let out = a.out.clone().unwrap_or_else(|| Path::new("studies").join(name));
    if out.join("table.md").exists() && !a.force {
        bail!("{} already holds {name} results (pass --force to replace them)", out.display());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    Ok(out)
}

fn write(out: &Path, file: &str, bytes: &[u8]) -> Result<()> {
    Ok(datagen::tensorfile::write_atomic(&out.join(file), bytes, true)?)
}

/// The paper's printed number for `key` (`report::paper`, the one place they are typed in); a
/// key it lacks is an error, never a blank cell.
fn paper(key: &str) -> Result<&'static str> {
    Ok(paper_number(key)?.point)
}

/// The paper's printed number and interval for `key`, as `point [lo, hi]`.
fn paper_ci(key: &str) -> Result<String> {
    let p = paper_number(key)?;
    Ok(match p.ci {
        Some((lo, hi)) => format!("{} [{lo}, {hi}]", p.point),
        None => p.point.to_string(),
    })
}

fn paper_number(key: &str) -> Result<&'static crate::report::paper::PaperNumber> {
    crate::report::paper::lookup(key).with_context(|| format!("report::paper has no number '{key}'"))
}

/// A witness figure: a line chart in `out`, no marker, replacing an earlier one.
fn chart(out: &Path, file: &str, title: &str, x: &str, y: &str, series: &[Series]) -> Result<()> {
    figures::line_chart(&out.join(file), title, x, y, series, None, true)
}

/// E3 (P5): known-model sample allocation. Twelve independent coordinates (prior variances
/// 0.6..1.4, noise 0.25, weights 24, 12, 6, 3, 0.15 x 8), 36 equal-cost queries: uniform,
/// uncertainty-only and future-loss greedy allocations, exact expected losses, and a 2,000-draw
/// Monte Carlo check of the greedy policy. Writes e3.json, curves.csv, table.md, loss.png.
pub fn e3(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e3")?;
    let r = belief::witness::e3(2000);
    write(&out, "e3.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    #[derive(serde::Serialize)]
    struct Row {
        queries: usize,
        uniform: f64,
        uncertainty_only: f64,
        future_loss: f64,
    }
    let rows: Vec<Row> = (0..=r.budget)
        .map(|k| Row {
            queries: k,
            uniform: r.uniform_curve[k],
            uncertainty_only: r.uncertainty_curve[k],
            future_loss: r.future_loss_curve[k],
        })
        .collect();
    super::write_csv(&out.join("curves.csv"), &rows)?;
    let md = format!(
        "E3 (P5), 36 equal-cost scalar queries.\n\n| policy | allocation | expected loss | paper |\n|---|---|---|---|\n| uniform | {:?} | {:.6} | {} |\n| uncertainty only | {:?} | {:.6} | {} (\"both allocate three per coordinate\") |\n| future-loss greedy | {:?} | {:.6} | {} |\n\nReduction vs uniform: {:.2}% (paper {}%). Monte Carlo ({} draws) of the greedy policy: mean {:.6}, 95% CI [{:.6}, {:.6}] (paper {} with its own draws).\n",
        r.uniform_allocation,
        r.uniform_loss,
        paper("e3.uniform_loss")?,
        r.uncertainty_allocation,
        r.uncertainty_loss,
        paper("e3.uncertainty_only_loss")?,
        r.future_loss_allocation,
        r.future_loss_loss,
        paper("e3.future_loss_greedy_loss")?,
        100.0 * r.reduction,
        paper("e3.reduction_vs_uniform")?,
        r.monte_carlo_draws,
        r.monte_carlo.0,
        r.monte_carlo.1,
        r.monte_carlo.2,
        paper_ci("e3.monte_carlo_greedy_loss")?
    );
    write(&out, "table.md", md.as_bytes())?;
    let pts = |c: &[f64]| c.iter().enumerate().map(|(k, &v)| (k as f64, v.log10())).collect();
    chart(
        &out,
        "loss.png",
        "E3 (Figure 5): expected future loss vs queries",
        "queries",
        "log10 expected loss",
        &[
            Series { name: "uniform", points: pts(&r.uniform_curve), color: figures::GREY },
            Series { name: "uncertainty only", points: pts(&r.uncertainty_curve), color: figures::ORANGE },
            Series { name: "future-loss greedy (P5)", points: pts(&r.future_loss_curve), color: figures::BLUE },
        ],
    )?;
    print!("{md}");
    Ok(())
}

/// E5: nuisance state and query synergy (P4), double counting, and the causal future bit (P3),
/// all exact. Writes e5.json, table.md, nuisance.csv, double-counting.csv, nuisance.png and
/// double-counting.png.
pub fn e5(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e5")?;
    let r = belief::witness::e5();
    write(&out, "e5.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    let md = format!(
        "E5, exact.\n\n| quantity | ours | paper |\n|---|---|---|\n| task variance, nuisance retained (known) | {:.5} | {} |\n| task variance, nuisance deleted | {:.5} | {} |\n| one ray counted twenty times | {:.6} | {} |\n| value of h2 alone | {:.5} | {} |\n| value of h2 after h1 | {:.5} | {} |\n| value of h1 alone | {:.5} | |\n| future bit: teacher MSE / best causal MSE | {} / {} | {} / {} |\n",
        r.task_variance_nuisance_known,
        paper("e5.task_variance_nuisance_known")?,
        r.task_variance_nuisance_deleted,
        paper("e5.task_variance_nuisance_deleted")?,
        r.variance_counted_twenty_times,
        paper("e5.one_ray_counted_twenty_times")?,
        r.second_query_alone,
        paper("e5.value_of_h2_alone")?,
        r.second_query_after_first,
        paper("e5.value_of_h2_after_h1")?,
        r.first_query_value,
        r.teacher_mse,
        r.causal_mse,
        paper("e5.future_bit_teacher_mse")?,
        paper("e5.future_bit_causal_mse")?
    );
    write(&out, "table.md", md.as_bytes())?;
    #[derive(serde::Serialize)]
    struct Nuisance {
        nuisance_variance: f64,
        task_variance: f64,
    }
    #[derive(serde::Serialize)]
    struct Counted {
        copies: usize,
        reported_variance: f64,
        actual_mse: f64,
    }
    let rows: Vec<Nuisance> = r
        .nuisance_curve
        .iter()
        .map(|&(nuisance_variance, task_variance)| Nuisance { nuisance_variance, task_variance })
        .collect();
    super::write_csv(&out.join("nuisance.csv"), &rows)?;
    let rows: Vec<Counted> = r
        .double_counting
        .iter()
        .map(|&(copies, reported_variance, actual_mse)| Counted { copies, reported_variance, actual_mse })
        .collect();
    super::write_csv(&out.join("double-counting.csv"), &rows)?;
    chart(
        &out,
        "nuisance.png",
        "E5: task variance after y = x1 + x2 + e vs the nuisance variance kept",
        "nuisance variance retained in the state (0 = known, 1 = deleted)",
        "posterior variance of x1",
        &[Series { name: "Var(x1 | y)", points: r.nuisance_curve.clone(), color: figures::BLUE }],
    )?;
    let dc =
        |f: &dyn Fn(&(usize, f64, f64)) -> f64| r.double_counting.iter().map(|x| (x.0 as f64, f(x).log10())).collect();
    chart(
        &out,
        "double-counting.png",
        "E5: one ray counted k times as independent evidence",
        "times counted",
        "log10 variance",
        &[
            Series { name: "reported posterior variance", points: dc(&|x| x.1), color: figures::RED },
            Series { name: "actual MSE of that estimate", points: dc(&|x| x.2), color: figures::BLUE },
        ],
    )?;
    print!("{md}");
    Ok(())
}

/// E1/E2 options.
#[derive(clap::Args)]
pub struct AtlasArgs {
    #[command(flatten)]
    witness: WitnessArgs,
    /// Pan the visit camera over columns 0..23 instead of holding it (the return's low columns
    /// are then seen in few visit frames: the thin-evidence variant). Default output:
    /// studies/e1-pan or studies/e2-pan.
    #[arg(long)]
    pan: bool,
}

/// E1 (static material) and E2 (hidden material change): the atlas witness over 24 noise
/// seeds. Writes summary.json, records.csv (seed x method x return frame), table.md,
/// return-mse.png and revisit.png (the first return frame of seed 0: truth, then each method).
pub fn atlas(args: AtlasArgs, changed: bool) -> Result<()> {
    let AtlasArgs { witness: a, pan } = args;
    use belief::atlas::{self, METHODS, Method};
    use rayon::prelude::*;
    let name = match (changed, pan) {
        (false, false) => "e1",
        (true, false) => "e2",
        (false, true) => "e1-pan",
        (true, true) => "e2-pan",
    };
    let out = prepare(&a, name)?;
    let pb = super::progress(atlas::SEEDS as u64, name);
    let runs: Vec<_> = (0..atlas::SEEDS)
        .into_par_iter()
        .map(|s| {
            let r = atlas::simulate(s, changed, pan);
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let (runs, revisits): (Vec<atlas::Run>, Vec<atlas::Revisit>) = runs.into_iter().unzip();
    let sum = atlas::AtlasSummary::of(name, &runs);
    super::write_csv(&out.join("records.csv"), &sum.records)?;
    let (first_red, all_red, never) =
        (sum.world_vs_screen_first_return, sum.world_vs_screen_all_return, sum.never_observed);
    let summary = serde_json::json!({
        "study": name,
        "seeds": atlas::SEEDS,
        "methods": sum.methods,
        "world_vs_screen_first_return_reduction": first_red,
        "world_vs_screen_all_return_reduction": all_red,
        "first_return_cells_never_observed": never,
    });
    write(&out, "summary.json", serde_json::to_string_pretty(&summary)?.as_bytes())?;
    let ci = |e: (f64, f64, f64)| format!("{:.6} [{:.6}, {:.6}]", e.0, e.1, e.2);
    let s = |m: Method| sum.method(m);
    let printed: [String; 4] = if changed {
        [
            String::new(),
            "(restarted)".into(),
            format!("{} (stale)", paper_ci("e2.world.first_return_mse")?),
            paper_ci("e2.versioned.first_return_mse")?,
        ]
    } else {
        [
            String::new(),
            format!("{}; all 24: {}", paper_ci("e1.screen.first_return_mse")?, paper("e1.screen.all_return_mse")?),
            format!("{}; all 24: {}", paper_ci("e1.world.first_return_mse")?, paper("e1.world.all_return_mse")?),
            "(= world)".into(),
        ]
    };
    let mut md = format!(
        "{} ({} noise seeds; 95% seed-bootstrap intervals, 10,000 resamples). Output (radiance) MSE over the 64 x 48 viewport.{}\n\n| method | first return frame | all 24 return frames | paper |\n|---|---|---|---|\n",
        if changed { "E2, hidden material change" } else { "E1, static material" },
        atlas::SEEDS,
        if pan { " Visit camera: panning (--pan, the thin-evidence variant)." } else { "" }
    );
    for (sm, p) in sum.methods.iter().zip(printed) {
        md += &format!("| {} | {} | {} | {p} |\n", sm.method.name(), ci(sm.first_return), ci(sm.all_return));
    }
    if changed {
        md += &format!(
            "\nStale world / screen on the first return: {:.2}x (paper {}x). Versioned reset / screen: {:.4} (paper: matches screen).\n",
            s(Method::World).first_return.0 / s(Method::Screen).first_return.0,
            paper("e2.stale_world_over_screen.first_return")?,
            s(Method::Versioned).first_return.0 / s(Method::Screen).first_return.0,
        );
    } else {
        md += &format!(
            "\nWorld vs screen, first return: {:.2}% lower [{:.2}, {:.2}] (paper {}%); all 24 return frames: {:.2}% lower [{:.2}, {:.2}] (paper {}%).\n",
            100.0 * first_red.0,
            100.0 * first_red.1,
            100.0 * first_red.2,
            paper("e1.world_vs_screen.first_return")?,
            100.0 * all_red.0,
            100.0 * all_red.1,
            100.0 * all_red.2,
            paper("e1.world_vs_screen.all_return")?
        );
    }
    md += &format!(
        "First-return viewport cells never observed before the return: {:.2}% (mean over seeds).\n",
        100.0 * never
    );
    md += &format!(
        "\nFigures: return-mse.png (output MSE per return frame, mean over seeds); revisit.png (seed 0, first return frame, left to right: truth, {}).\n",
        METHODS.map(|m| m.name()).join(", ")
    );
    write(&out, "table.md", md.as_bytes())?;
    let colour = |m: Method| match m {
        Method::Frame => figures::GREY,
        Method::Screen => figures::ORANGE,
        Method::World => figures::BLUE,
        Method::Versioned => figures::GREEN,
    };
    let series: Vec<Series> = METHODS
        .iter()
        .zip(&sum.mean_return_mse)
        .map(|(&m, mse)| Series {
            name: m.name(),
            points: mse.iter().enumerate().map(|(k, &v)| (k as f64, v.log10())).collect(),
            color: colour(m),
        })
        .collect();
    chart(
        &out,
        "return-mse.png",
        if changed { "E2 (Figure 4): changed-material revisit" } else { "E1 (Figure 3): static-material revisit" },
        "return frame",
        "log10 output MSE (mean over seeds)",
        &series,
    )?;
    let revisit = &revisits[0];
    let tile = |v: &[f64]| {
        let rgb: Vec<[f64; 3]> = v.iter().map(|&x| [x; 3]).collect();
        datagen::image::from_grid(&rgb, atlas::ROWS, atlas::VIEW_COLS, 4)
    };
    let tiles: Vec<_> =
        std::iter::once(tile(&revisit.truth)).chain(revisit.estimates.iter().map(|e| tile(e))).collect();
    let columns: Vec<String> =
        std::iter::once("truth".to_string()).chain(METHODS.iter().map(|m| m.name().to_string())).collect();
    crate::figures::labelled_sheet(
        &out.join("revisit.png"),
        &format!(
            "{}: the first return frame, seed 0 (material estimates, 64 x 48 viewport)",
            if changed { "E2" } else { "E1" }
        ),
        &columns,
        &["first return".to_string()],
        &tiles,
    )?;
    print!("{md}");
    Ok(())
}

/// E4 (P9): rank-four task-weighted transform coding, exact and 100,000 Monte Carlo draws,
/// against the W-blind code and 1,000 random transforms. Writes e4.json, by-rank.csv,
/// table.md, distortion.png.
pub fn e4(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e4")?;
    let r = belief::witness::e4(100_000, 1000);
    write(&out, "e4.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    super::write_csv(&out.join("by-rank.csv"), &r.by_rank)?;
    let md = format!(
        "E4 (P9), rank {}, {} draws (our source: the paper does not print its Σ and W).\n\n| code | predicted weighted distortion | measured | paper |\n|---|---|---|---|\n| optimal (leading eigenvectors of K) | {:.6} | {:.6} | {} / {} (its own source) |\n| W-blind (leading eigenvectors of Σ) | {:.6} | {:.6} | |\n| {} random orthonormal transforms: min / mean / max | {:.6} / {:.6} / {:.6} | | |\n",
        r.rank,
        r.draws,
        r.predicted,
        r.measured,
        paper("e4.optimal_predicted_distortion")?,
        paper("e4.optimal_measured_distortion")?,
        r.unweighted_predicted,
        r.unweighted_measured,
        r.random_transforms,
        r.random.0,
        r.random.1,
        r.random.2
    );
    write(&out, "table.md", md.as_bytes())?;
    let pts =
        |f: fn(&belief::witness::RankDistortion) -> f64| r.by_rank.iter().map(|x| (x.rank as f64, f(x))).collect();
    chart(
        &out,
        "distortion.png",
        "E4 (Figure 6): weighted distortion vs rank",
        "rank r",
        "expected W-weighted error",
        &[
            Series { name: "random transforms (mean)", points: pts(|x| x.random_mean), color: figures::GREY },
            Series { name: "W-blind (PCA of Σ)", points: pts(|x| x.unweighted), color: figures::ORANGE },
            Series { name: "optimal, eq. 25", points: pts(|x| x.optimal), color: figures::BLUE },
        ],
    )?;
    print!("{md}");
    Ok(())
}

/// E6: two weak signals with correlated noise, updated jointly (correct), as if independent,
/// and by the §15 decorrelated sequential update; predicted vs 150,000-draw measured risk.
/// Writes e6.json, table.md, risk.csv, risk.png.
pub fn e6(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e6")?;
    let r = belief::witness::e6(150_000);
    write(&out, "e6.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    let md = format!(
        "E6, {} draws (our model: x ~ N(0, 1), s_i = x + e_i, Var e_i = {}, correlation {}; the paper prints only its outcome).\n\n| update | predicted risk | measured | paper (its own model) |\n|---|---|---|---|\n| correct joint | {:.6} | {:.6} | {} / {} |\n| independence assumed | {:.6} | {:.6} (exact {:.6}) | {} / {} |\n| decorrelated sequential (§15) | {:.6} | {:.6} | |\n\nThe independence model understates its realised risk by {:.2}% (paper {}%).\n",
        r.draws,
        belief::witness::E6_NOISE_VAR,
        belief::witness::E6_CORRELATION,
        r.correct_predicted,
        r.correct_measured,
        paper("e6.correct_joint_predicted_risk")?,
        paper("e6.correct_joint_measured_risk")?,
        r.independent_predicted,
        r.independent_measured,
        r.independent_exact,
        paper("e6.independence_predicted_risk")?,
        paper("e6.independence_measured_risk")?,
        r.decorrelated_predicted,
        r.decorrelated_measured,
        100.0 * r.understatement,
        paper("e6.independence_understatement")?
    );
    write(&out, "table.md", md.as_bytes())?;
    #[derive(serde::Serialize)]
    struct Row {
        update: &'static str,
        predicted_risk: f64,
        measured_risk: f64,
    }
    let rows = [
        Row { update: "correct_joint", predicted_risk: r.correct_predicted, measured_risk: r.correct_measured },
        Row {
            update: "independence_assumed",
            predicted_risk: r.independent_predicted,
            measured_risk: r.independent_measured,
        },
        Row {
            update: "decorrelated_sequential",
            predicted_risk: r.decorrelated_predicted,
            measured_risk: r.decorrelated_measured,
        },
    ];
    super::write_csv(&out.join("risk.csv"), &rows)?;
    let est = |p: f64| figures::Estimate { mean: p, lo: p, hi: p };
    figures::interval_panels(
        &out.join("risk.png"),
        "E6: predicted vs measured posterior risk",
        "log10 expected MSE",
        &["correct joint", "independence assumed", "decorrelated (§15)"],
        &[("predicted", figures::BLUE), ("measured", figures::ORANGE)],
        &[
            vec![est(r.correct_predicted), est(r.correct_measured)],
            vec![est(r.independent_predicted), est(r.independent_measured)],
            vec![est(r.decorrelated_predicted), est(r.decorrelated_measured)],
        ],
        true,
    )?;
    print!("{md}");
    Ok(())
}
