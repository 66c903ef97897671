//! `aureole study e3|e5`: the belief layer's closed-form witnesses (paper §29.1-29.2).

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

/// E3 (P5): known-model sample allocation. Twelve independent coordinates (prior variances
/// 0.6..1.4, noise 0.25, weights 24, 12, 6, 3, 0.15 x 8), 36 equal-cost queries: uniform,
/// uncertainty-only and future-loss greedy allocations, exact expected losses, and a 2,000-draw
/// Monte Carlo check of the greedy policy. Writes e3.json, curves.csv, table.md, loss.png.
pub fn e3(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e3")?;
    let r = belief::witness::e3(2000);
    write(&out, "e3.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    let mut csv = String::from("queries,uniform,uncertainty_only,future_loss\n");
    for k in 0..=r.budget {
        csv += &format!("{k},{},{},{}\n", r.uniform_curve[k], r.uncertainty_curve[k], r.future_loss_curve[k]);
    }
    write(&out, "curves.csv", csv.as_bytes())?;
    let md = format!(
        "E3 (P5), 36 equal-cost scalar queries.\n\n| policy | allocation | expected loss | paper |\n|---|---|---|---|\n| uniform | {:?} | {:.6} | 3.415583 |\n| uncertainty only | {:?} | {:.6} | 3.415583 (\"both allocate three per coordinate\") |\n| future-loss greedy | {:?} | {:.6} | 1.584705 |\n\nReduction vs uniform: {:.2}% (paper 53.60%). Monte Carlo ({} draws) of the greedy policy: mean {:.6}, 95% CI [{:.6}, {:.6}] (paper 1.560422 [1.516022, 1.604822] with its own draws).\n",
        r.uniform_allocation,
        r.uniform_loss,
        r.uncertainty_allocation,
        r.uncertainty_loss,
        r.future_loss_allocation,
        r.future_loss_loss,
        100.0 * r.reduction,
        r.monte_carlo_draws,
        r.monte_carlo.0,
        r.monte_carlo.1,
        r.monte_carlo.2
    );
    write(&out, "table.md", md.as_bytes())?;
    let pts = |c: &[f64]| c.iter().enumerate().map(|(k, &v)| (k as f64, v.log10())).collect();
    figures::line_chart(
        &out.join("loss.png"),
        "E3 (Figure 5): expected future loss vs queries",
        "queries",
        "log10 expected loss",
        &[
            Series { name: "uniform", points: pts(&r.uniform_curve), color: figures::GREY },
            Series { name: "uncertainty only", points: pts(&r.uncertainty_curve), color: figures::ORANGE },
            Series { name: "future-loss greedy (P5)", points: pts(&r.future_loss_curve), color: figures::BLUE },
        ],
        None,
        true,
    )?;
    print!("{md}");
    Ok(())
}

/// E5: nuisance state and query synergy (P4), double counting, and the causal future bit (P3),
/// all exact. Writes e5.json and table.md.
pub fn e5(a: WitnessArgs) -> Result<()> {
    let out = prepare(&a, "e5")?;
    let r = belief::witness::e5();
    write(&out, "e5.json", serde_json::to_string_pretty(&r)?.as_bytes())?;
    let md = format!(
        "E5, exact.\n\n| quantity | ours | paper |\n|---|---|---|\n| task variance, nuisance retained (known) | {:.5} | 0.09091 |\n| task variance, nuisance deleted | {:.5} | 0.52381 |\n| one ray counted twenty times | {:.6} | 0.004975 |\n| value of h2 alone | {:.5} | 0 |\n| value of h2 after h1 | {:.5} | 0.36350 |\n| value of h1 alone | {:.5} | |\n| future bit: teacher MSE / best causal MSE | {} / {} | 0 / 1 |\n",
        r.task_variance_nuisance_known,
        r.task_variance_nuisance_deleted,
        r.variance_counted_twenty_times,
        r.second_query_alone,
        r.second_query_after_first,
        r.first_query_value,
        r.teacher_mse,
        r.causal_mse
    );
    write(&out, "table.md", md.as_bytes())?;
    print!("{md}");
    Ok(())
}
