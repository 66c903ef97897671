//! `aureole study e8|e9|e10`: the physical studies' outputs (records, summary, table, figures).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use datagen::SceneRange;
use renderer::methods::Method;
use renderer::schedule::Phase;
use renderer::studies::{
    KnownMotion, MAIN_BUDGET, PhysicalStudy, SceneMeans, StudyPlan, VIEWPORT_RECEIVERS, batch_median,
};
use renderer::study::{FrameRecord, Schedule, StudyConfig, Timing};

use super::write_csv;
use crate::figures::{self, Series};

/// E8 (paper §29.5) / E9 (§29.6): the physical ray benchmark over the camera schedule.
///
/// 44 frames per scene (cold 4, warm 16, a 500-tick gap, revisit 8, relight 8, hidden change 8),
/// a 16 x 20 receiver viewport, 2 fresh shadow rays per receiver per frame, 3 sampling
/// replicates, common random numbers across methods. E8 runs raw importance, neural CV, constant
/// world CV, screen CV, world CV, active world CV and world plug-in on scenes 100-107; E9 runs
/// raw importance, world CV, active world CV, screen CV and the guarded active method on scenes
/// 300-307 with new sampling seeds. Expected MSE is exact (R2, computed offline after each
/// estimate); the plug-in row is its squared bias. Writes records.csv (one row per scene,
/// replicate, frame and method), summary.json, table.md and figures: mse-intervals.png
/// (scene-bootstrap intervals per method and phase), previews.png (actual estimates beside the
/// exact reference), hidden-change.png (response to the change) and mse-by-phase.png.
#[derive(clap::Args)]
pub struct PhysicalArgs {
    /// Output directory (default studies/<study>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Prior checkpoint (default: the embedded prior).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Scene ids (default 100-107 for E8, 300-307 for E9, 400-411 for E10).
    #[arg(long)]
    pub scenes: Option<String>,
    /// Run the study on your own scene files instead of generated scenes (repeat the flag, or
    /// give several: `--scenes-file a.toml b.toml`); their ids must be distinct and
    /// contiguous. The schedule's relight, hidden change and announced motion are drawn per
    /// scene id and sphere, as for floor36. Needs --out (the shipped study directories hold
    /// the floor36 runs).
    #[arg(long, num_args = 1.., value_name = "FILE", conflicts_with_all = ["scenes", "shard"], requires = "out")]
    pub scenes_file: Vec<PathBuf>,
    #[arg(long, default_value_t = 3)]
    pub replicates: u32,
    /// Per-receiver query budgets, comma-separated; must include 2 (the protocol's budget,
    /// used by the tables). Default 2 for E8/E9 and 2,1,4,8 for E10.
    #[arg(long)]
    pub budgets: Option<String>,
    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
    /// Run only shard i of n of the scenes (e.g. 0/8), writing its records and shard.json
    /// into --out; `aureole study merge` then makes the whole study from all n shards,
    /// byte-identical to the single run's records. For array jobs (docs/SCALE-OUT.md).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<datagen::Shard>,
}

/// What the aggregation needs besides the records: the run's settings and the prior's identity
/// (a shard writes it to `shard.json`; `aureole study merge` checks the shards agree on it).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunMeta {
    pub study: PhysicalStudy,
    pub scenes: SceneRange,
    pub replicates: u32,
    pub budgets: Vec<usize>,
    pub architecture: String,
    pub selected_epoch: String,
    pub checkpoint_sha256: String,
    pub p_const: f64,
    /// The scene files the run used (path and SHA-256 of the file), if not generated scenes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scene_files: Vec<String>,
}

/// One shard's record of itself (beside its records.csv, timings.csv and previews.json).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct ShardFile {
    pub meta: RunMeta,
    pub shard: datagen::Shard,
    /// The scenes this shard ran (None: more shards than scenes).
    pub shard_scenes: Option<SceneRange>,
    pub prior_seconds: f64,
    pub wall_seconds: f64,
}

pub const SHARD_FILE: &str = "shard.json";
const PREVIEWS_FILE: &str = "previews.json";

/// The simulated part of a study: what the records are made of.
pub struct Simulation {
    pub records: Vec<FrameRecord>,
    pub timings: Vec<Timing>,
    pub previews: Vec<renderer::study::Preview>,
    pub prior_seconds: f64,
    pub wall_seconds: f64,
}

pub fn run(a: PhysicalArgs, w: PhysicalStudy) -> Result<()> {
    let plan = w.plan();
    let name = plan.name;
    let out = a.out.clone().unwrap_or_else(|| Path::new("studies").join(name));
    if out.join("records.csv").exists() && !a.force {
        bail!("{} already holds {name} results (pass --force to replace them)", out.display());
    }
    let files = if a.scenes_file.is_empty() { None } else { Some(datagen::scenedir::load_files(&a.scenes_file)?) };
    // The studies' viewports pan across floor36's receiver grid (and their schedules are
    // defined on it); another layout renders with `aureole render`.
    if let Some(f) = &files
        && let Some((s, p)) = f.scenes.iter().zip(&f.files).find(|(s, _)| !s.receivers.is_floor36())
    {
        bail!(
            "{}: scene {} has its own receivers ({} of them); the physical studies' viewports pan across floor36's {} x {} grid, so they take scene files with that grid only (render it with `aureole render --scene`)",
            p.display(),
            s.id,
            s.receivers.len(),
            datagen::scene::ROWS,
            datagen::scene::COLS
        );
    }
    // A study runs its own schedule (relight, hidden change, announced motion); a file's own
    // motion and views would be silently replaced, so it is refused.
    if let Some(f) = &files
        && let Some(p) = f.files.iter().zip(&f.scheduled).find_map(|(p, &s)| s.then_some(p))
    {
        bail!(
            "{}: the file announces its own motion or views ([schedule] or keyframes); the physical studies run schedules of their own, so they take still scenes only (render its schedule with `aureole render --scene`)",
            p.display()
        );
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let scenes: SceneRange = match &files {
        Some(f) => f.range,
        None => a.scenes.as_deref().unwrap_or(plan.default_scenes).parse()?,
    };
    let scene_files = match &files {
        Some(f) => f
            .files
            .iter()
            .map(|p| {
                let bytes = std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?;
                Ok(format!("{} sha256:{}", p.display(), datagen::tensorfile::sha256_hex(&bytes)))
            })
            .collect::<Result<Vec<_>>>()?,
        None => Vec::new(),
    };
    let budgets: Vec<usize> = a
        .budgets
        .as_deref()
        .unwrap_or(plan.default_budgets)
        .split(',')
        .map(|s| s.trim().parse::<usize>().with_context(|| format!("budget {s:?} is not a count")))
        .collect::<Result<_>>()?;
    if !budgets.contains(&MAIN_BUDGET) || budgets.contains(&0) {
        bail!("--budgets must include {MAIN_BUDGET} (the protocol's budget) and no 0, got {budgets:?}");
    }
    if a.replicates == 0 {
        bail!("--replicates must be at least 1");
    }
    let ck = super::checkpoint(a.checkpoint.as_deref())?;
    let meta = RunMeta {
        study: w,
        scenes,
        replicates: a.replicates,
        budgets: budgets.clone(),
        architecture: ck.metadata()["architecture"].clone(),
        selected_epoch: ck.metadata().get("selected_epoch").map_or("?", |s| s).to_string(),
        checkpoint_sha256: ck.content_sha256(),
        p_const: ck.train_mean_visibility()?,
        scene_files,
    };
    let given = files.map(|f| std::sync::Arc::new(f.scenes));
    let Some(shard) = a.shard else {
        let sim = simulate(&plan, w, &meta, scenes, &ck, given)?;
        return aggregate(&out, &plan, w, &meta, sim);
    };
    // A shard runs its scenes (all replicates and budgets of each) and writes only records.
    let mine = scenes.shard(shard);
    let sim = match mine {
        Some(range) => simulate(&plan, w, &meta, range, &ck, None)?,
        None => {
            Simulation { records: vec![], timings: vec![], previews: vec![], prior_seconds: 0.0, wall_seconds: 0.0 }
        }
    };
    write_csv(&out.join("records.csv"), &sim.records)?;
    write_csv(&out.join("timings.csv"), &sim.timings)?;
    datagen::tensorfile::write_atomic(&out.join(PREVIEWS_FILE), &serde_json::to_vec(&sim.previews)?, true)?;
    let file =
        ShardFile { meta, shard, shard_scenes: mine, prior_seconds: sim.prior_seconds, wall_seconds: sim.wall_seconds };
    datagen::tensorfile::write_atomic(
        &out.join(SHARD_FILE),
        (serde_json::to_string_pretty(&file)? + "\n").as_bytes(),
        true,
    )?;
    println!(
        "shard {shard} of {name} (scenes {}): {} records in {}; merge all {} shards with `aureole study merge`",
        mine.map_or("none".to_string(), |r| r.to_string()),
        sim.records.len(),
        out.display(),
        shard.count
    );
    Ok(())
}

/// Runs the study's scenes `range` (every replicate and budget): the floor36 scenes of those
/// ids, or `given` (a user's scene files, covering `range`).
fn simulate(
    plan: &StudyPlan,
    w: PhysicalStudy,
    meta: &RunMeta,
    range: SceneRange,
    ck: &infer::Checkpoint,
    given: Option<std::sync::Arc<Vec<datagen::Scene>>>,
) -> Result<Simulation> {
    let counterfactual =
        (w == PhysicalStudy::E10).then(crate::embedded::counterfactual).transpose()?.map(std::sync::Arc::new);
    let pb = super::progress((range.len() as u32 * meta.replicates) as u64 * meta.budgets.len() as u64, plan.name);
    let t0 = Instant::now();
    let mut sim =
        Simulation { records: vec![], timings: vec![], previews: vec![], prior_seconds: 0.0, wall_seconds: 0.0 };
    for &budget in &meta.budgets {
        let cfg = StudyConfig {
            name: plan.name.into(),
            schedule: plan.schedule,
            scenes: range.ids().collect(),
            replicates: meta.replicates,
            methods: plan.methods.clone(),
            sampling_seed: plan.seed.into(),
            rays_per_receiver: budget,
            // The previews are the whole study's first scene, whichever shard runs it.
            preview: (budget == MAIN_BUDGET && range.ids().any(|s| s == meta.scenes.first))
                .then_some((meta.scenes.first, 0)),
            preview_frames: plan.preview_frames.clone(),
            counterfactual: counterfactual.clone(),
            scene_files: given.clone(),
        };
        let res = renderer::study::run(&cfg, ck, meta.p_const, || pb.inc(1));
        sim.records.extend(res.records);
        sim.timings.extend(res.timings);
        sim.previews.extend(res.previews);
        sim.prior_seconds += res.prior_seconds;
    }
    pb.finish_and_clear();
    sim.wall_seconds = t0.elapsed().as_secs_f64();
    Ok(sim)
}

/// `aureole study merge`: the shards' records in the single run's order, then the single run's
/// summary, tables and figures.
pub fn merge(out: &Path, shards: &[std::path::PathBuf], force: bool) -> Result<()> {
    use crate::records::{read_csv, read_json};
    if shards.is_empty() {
        bail!("name the shard directories to merge");
    }
    let mut files = Vec::new();
    for d in shards {
        let p = d.join(SHARD_FILE);
        let bytes = datagen::tensorfile::read_bounded(&p, 1 << 20).with_context(|| {
            format!("{} is not a shard directory (run `aureole study e8 --shard i/n`)", d.display())
        })?;
        let f: ShardFile =
            serde_json::from_slice(&bytes).with_context(|| format!("{}: not a shard record", p.display()))?;
        // The file is input like any other: ranges and indices are checked, not trusted.
        let ranges_ok = [Some(f.meta.scenes), f.shard_scenes].iter().flatten().all(|r| r.first <= r.last)
            && f.shard.count > 0
            && f.shard.index < f.shard.count
            && f.meta.replicates > 0
            && f.meta.budgets.contains(&MAIN_BUDGET)
            && f.shard_scenes == f.meta.scenes.shard(f.shard);
        if !ranges_ok {
            bail!("{}: inconsistent shard record (scenes, shard index or budgets)", p.display());
        }
        files.push((d, f));
    }
    let meta = files[0].1.meta.clone();
    let count = files[0].1.shard.count;
    for (d, f) in &files {
        if f.meta != meta {
            bail!(
                "{} is a shard of another run ({} scenes {}, budgets {:?}) than {} ({} scenes {}, budgets {:?})",
                d.display(),
                f.meta.study,
                f.meta.scenes,
                f.meta.budgets,
                files[0].0.display(),
                meta.study,
                meta.scenes,
                meta.budgets
            );
        }
        if f.shard.count != count {
            bail!(
                "{} is shard {} but {} is shard {}: one split, please",
                d.display(),
                f.shard,
                files[0].0.display(),
                files[0].1.shard
            );
        }
    }
    let mut seen = vec![false; count as usize];
    for (d, f) in &files {
        if std::mem::replace(&mut seen[f.shard.index as usize], true) {
            bail!("shard {} is given twice ({})", f.shard, d.display());
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        bail!("shard {missing}/{count} is missing: every shard of the split is needed");
    }
    let w = meta.study;
    let plan = w.plan();
    if out.join("records.csv").exists() && !force {
        bail!("{} already holds {} results (pass --force to replace them)", out.display(), meta.study);
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut sim =
        Simulation { records: vec![], timings: vec![], previews: vec![], prior_seconds: 0.0, wall_seconds: 0.0 };
    files.sort_by_key(|(_, f)| f.shard.index);
    for (d, f) in &files {
        let records: Vec<FrameRecord> = read_csv(&d.join("records.csv"), 1 << 32)?;
        let range = f.shard_scenes;
        if let Some(r) = records.iter().find(|r| range.is_none_or(|g| !g.ids().any(|s| s == r.scene))) {
            bail!("{}: scene {} is not in this shard's scenes", d.display(), r.scene);
        }
        sim.records.extend(records);
        sim.timings.extend(read_csv::<Timing>(&d.join("timings.csv"), 1 << 32)?);
        sim.previews.extend(read_json::<Vec<renderer::study::Preview>>(&d.join(PREVIEWS_FILE), 1 << 28)?);
        sim.prior_seconds += f.prior_seconds;
        sim.wall_seconds += f.wall_seconds;
    }
    // The single run's order: budget by budget, scene by scene (stable within a scene).
    let budget_pos = |b: usize| meta.budgets.iter().position(|&x| x == b).unwrap_or(usize::MAX);
    sim.records.sort_by_key(|r| (budget_pos(r.budget), r.scene));
    sim.timings.sort_by_key(|t| (budget_pos(t.budget), t.scene));
    aggregate(out, &plan, w, &meta, sim)
}

/// Summary, tables and figures of a whole study from its simulation.
fn aggregate(out: &Path, plan: &StudyPlan, w: PhysicalStudy, meta: &RunMeta, sim: Simulation) -> Result<()> {
    let name = plan.name;
    let (scenes, budgets) = (meta.scenes, &meta.budgets);
    let Simulation { records, timings, previews: shown, prior_seconds, wall_seconds: wall } = sim;
    write_csv(&out.join("records.csv"), &records)?;
    write_csv(&out.join("timings.csv"), &timings)?;
    let main: Vec<&FrameRecord> = records.iter().filter(|r| r.budget == MAIN_BUDGET).collect();
    let scene_means = SceneMeans::of(&main);
    let overall = |m: Method, p: Phase| scene_means.overall(m, p);

    let mut md = format!(
        "Expected linear-RGB MSE per method and phase (mean over receivers, channels, frames, {} replicates, scenes {}; budget {MAIN_BUDGET} queries per receiver), prior {} (selected epoch {}).\n\n| method |",
        meta.replicates, scenes, meta.architecture, meta.selected_epoch
    );
    for p in &plan.phases {
        md += &format!(" {} |", p.name());
    }
    md += "\n|---|";
    md += &"---|".repeat(plan.phases.len());
    md += "\n";
    let mut table = serde_json::Map::new();
    for &m in &plan.methods {
        md += &format!("| {} |", m.name());
        let mut row = serde_json::Map::new();
        for &p in &plan.phases {
            let v = overall(m, p);
            md += &format!(" {v:.7} |");
            row.insert(p.name().into(), v.into());
        }
        md += "\n";
        table.insert(m.name().into(), row.into());
    }
    md += "\n| comparison | expected MSE reduction | 95% scene-bootstrap interval |\n|---|---|---|\n";
    let mut reductions = Vec::new();
    for &c in &plan.comparisons {
        let r = scene_means.reduction(name, c);
        md += &format!(
            "| {} vs {}, {} | {:.2}% | [{:.2}%, {:.2}%] |\n",
            c.a.name(),
            c.b.name(),
            c.phase.name(),
            100.0 * r.point,
            100.0 * r.lo,
            100.0 * r.hi
        );
        reductions.push(serde_json::json!({
            "a": c.a.name(), "b": c.b.name(), "phase": c.phase.name(), "reduction": r.point, "ci95": [r.lo, r.hi]
        }));
    }
    let batch_median = |m: Method, p: Option<Phase>, budget: usize| batch_median(&timings, m, p, budget);
    let timing: Vec<_> = plan
        .methods
        .iter()
        .map(|&m| serde_json::json!({"method": m.name(), "median_batch_us": batch_median(m, None, MAIN_BUDGET)}))
        .collect();
    md += &format!(
        "\nPrior evaluation: {:.1} ms in all ({} scene-replicates x {} budgets). Median online batch ({} receivers: freeze, draw, correct, commit; audit excluded) per method: {}. Wall time {wall:.1} s on {} threads.\n",
        prior_seconds * 1e3,
        scenes.len() as u32 * meta.replicates,
        budgets.len(),
        VIEWPORT_RECEIVERS,
        plan.methods
            .iter()
            .map(|&m| format!("{} {:.0} us", m.name(), batch_median(m, None, MAIN_BUDGET)))
            .collect::<Vec<_>>()
            .join(", "),
        rayon::current_num_threads()
    );
    let mut summary = serde_json::json!({
        "study": name, "scenes": scenes.to_string(), "replicates": meta.replicates, "budgets": budgets,
        "checkpoint_sha256": meta.checkpoint_sha256, "p_const": meta.p_const,
        "expected_mse": table, "reductions": reductions,
        "online_queries": main.iter().map(|r| r.queries).sum::<u64>(),
        "frame_method_records": main.len(),
        "timing": {"prior_seconds": prior_seconds, "per_method": timing, "wall_seconds": wall},
    });
    if !meta.scene_files.is_empty() {
        summary["scene_files"] = serde_json::json!(meta.scene_files);
        md += &format!("\nScenes from files: {}.\n", meta.scene_files.join(", "));
    }
    if w == PhysicalStudy::E10 {
        md += &known_motion_tables(out, &records, &timings, plan, budgets, &mut summary)?;
    }
    datagen::tensorfile::write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
        true,
    )?;
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    print!("{md}");
    figures_for(out, &main, plan, &overall)?;
    previews(out, &shown, plan)?;
    let groups: Vec<&str> = plan.phases.iter().map(|p| p.name()).collect();
    let items: Vec<(&str, plotters::style::RGBColor)> =
        plan.methods.iter().zip(palette()).map(|(m, c)| (m.name(), c)).collect();
    let values: Vec<Vec<figures::Estimate>> = plan
        .phases
        .iter()
        .map(|&p| {
            plan.methods
                .iter()
                .map(|&m| {
                    let i = scene_means.mean(name, m, p);
                    figures::Estimate { mean: i.point, lo: i.lo, hi: i.hi }
                })
                .collect()
        })
        .collect();
    figures::interval_panels(
        &out.join("mse-intervals.png"),
        &format!("{}: expected MSE per method and phase, 95% scene-bootstrap intervals", name.to_uppercase()),
        "log10 expected MSE",
        &groups,
        &items,
        &values,
        true,
    )?;
    println!("wrote {}/ (records.csv, timings.csv, summary.json, table.md, figures)", out.display());
    Ok(())
}

/// E10's §29.7 table (smooth MSE, queries, jump and return MSE, median smooth batch, false
/// accepts) and the matched-time Pareto fronts over budgets.
fn known_motion_tables(
    out: &Path,
    records: &[FrameRecord],
    timings: &[Timing],
    plan: &StudyPlan,
    budgets: &[usize],
    summary: &mut serde_json::Value,
) -> Result<String> {
    let known = KnownMotion::new(records, timings);
    let mut md = format!(
        "\n### Known motion (paper §29.7 columns), budget {MAIN_BUDGET}\n\n| method | smooth MSE | queries/receiver (smooth) | jump MSE | return MSE | queries/receiver (return) | served exact per receiver (last smooth frame / return) | median smooth batch | false accepts, all phases (quadratic oracle / engine) | served-exact terms |\n|---|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut rows = serde_json::Map::new();
    for &m in &plan.methods {
        let row = known.row(m);
        md += &format!(
            "| {} | {:.7} | {:.3} | {:.7} | {:.7} | {:.3} | {:.2} / {:.2} | {:.0} us | {} / {} | {} |\n",
            m.name(),
            row.smooth_mse,
            row.smooth_queries_per_receiver,
            row.jump_mse,
            row.return_mse,
            row.return_queries_per_receiver,
            row.served_exact_per_receiver_last_smooth,
            row.served_exact_per_receiver_return,
            row.median_smooth_batch_us,
            row.false_accepts,
            row.false_accepts_engine,
            row.served_exact_terms,
        );
        rows.insert(m.name().into(), serde_json::to_value(&row)?);
    }
    summary["known_motion"] = rows.into();

    let pareto = known.pareto(&plan.methods, budgets);
    write_csv(&out.join("pareto.csv"), &pareto)?;
    md += "\nMatched time (smooth phase, budgets ";
    md += &budgets.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(", ");
    md += "): expected MSE / median batch per method and budget (pareto.csv, pareto-time.png, pareto-queries.png). Budgets above 2 use the C2 path estimate of the sequential risk (records' `risk` column).\n\n| method |";
    let mut sorted = budgets.to_vec();
    sorted.sort();
    for b in &sorted {
        md += &format!(" n = {b} |");
    }
    md += "\n|---|";
    md += &"---|".repeat(sorted.len());
    md += "\n";
    for &m in &plan.methods {
        md += &format!("| {} |", m.name());
        for &b in &sorted {
            let r = pareto.iter().find(|r| r.method == m && r.budget == b).expect("every pair");
            md += &format!(" {:.2e} / {:.0} us |", r.smooth_expected_mse, r.smooth_median_batch_us);
        }
        md += "\n";
    }
    use renderer::studies::ParetoRow;
    let log_time = |r: &ParetoRow| r.smooth_median_batch_us.log10();
    let queries = |r: &ParetoRow| r.smooth_queries_per_receiver;
    let time_label = format!("median smooth batch (us, {VIEWPORT_RECEIVERS} receivers)");
    // (file, axis label, the value plotted)
    type Axis<'a> = (&'a str, &'a str, &'a dyn Fn(&ParetoRow) -> f64);
    let axes: [Axis; 2] = [
        ("pareto-time.png", &time_label, &log_time),
        ("pareto-queries.png", "queries per receiver (smooth)", &queries),
    ];
    for (file, x_label, x) in axes {
        let series: Vec<Series> = plan
            .methods
            .iter()
            .zip(palette())
            .filter(|(m, _)| !m.spec().negative_control())
            .map(|(&m, color)| Series {
                name: m.name(),
                points: pareto
                    .iter()
                    .filter(|r| r.method == m)
                    .map(|r| (x(r), r.smooth_expected_mse.max(1e-300).log10()))
                    .collect(),
                color,
            })
            .collect();
        let x_label = if file == "pareto-time.png" { format!("log10 {x_label}") } else { x_label.to_string() };
        figures::line_chart(
            &out.join(file),
            "E10 smooth phase: error vs cost over budgets 1, 2, 4, 8 (points left to right: more budget)",
            &x_label,
            "log10 expected MSE",
            &series,
            None,
            true,
        )?;
    }
    Ok(md)
}

/// The methods' colours, in plan order: the first ten fixed (the shipped figures' colours),
/// any further ones generated (`figures::colour`), so a method never goes undrawn.
fn palette() -> impl Iterator<Item = plotters::style::RGBColor> {
    const FIRST: [plotters::style::RGBColor; 10] = [
        figures::GREY,
        figures::PURPLE,
        figures::GREEN,
        figures::ORANGE,
        figures::BLUE,
        figures::RED,
        plotters::style::RGBColor(23, 190, 207),
        plotters::style::RGBColor(188, 189, 34),
        plotters::style::RGBColor(140, 86, 75),
        plotters::style::RGBColor(227, 119, 194),
    ];
    FIRST.into_iter().chain((FIRST.len()..).map(figures::colour))
}

/// Mean of `f` per frame over a method's records.
fn per_frame(records: &[&FrameRecord], m: Method, f: impl Fn(&FrameRecord) -> f64) -> Vec<(f64, f64)> {
    let mut by_frame: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
    for r in records.iter().filter(|r| r.method == m) {
        let e = by_frame.entry(r.frame).or_insert((0.0, 0));
        e.0 += f(r);
        e.1 += 1;
    }
    by_frame.iter().map(|(&k, &(s, n))| (k as f64, s / n as f64)).collect()
}

/// One series per method: `f` averaged per frame, frames placed by `x` (None: left out) and
/// values shown as `y`.
fn per_frame_series<'a>(
    records: &[&FrameRecord],
    methods: impl Iterator<Item = (&'a Method, plotters::style::RGBColor)>,
    f: impl Fn(&FrameRecord) -> f64 + Copy,
    x: impl Fn(f64) -> Option<f64> + Copy,
    y: impl Fn(f64) -> f64 + Copy,
) -> Vec<Series<'a>> {
    methods
        .map(|(&m, color)| Series {
            name: m.name(),
            points: per_frame(records, m, f).into_iter().filter_map(|(k, v)| Some((x(k)?, y(v)))).collect(),
            color,
        })
        .collect()
}

fn figures_for(
    out: &Path,
    records: &[&FrameRecord],
    plan: &StudyPlan,
    overall: &dyn Fn(Method, Phase) -> f64,
) -> Result<()> {
    let phase_axis: Vec<String> = plan.phases.iter().enumerate().map(|(k, p)| format!("{k} {}", p.name())).collect();
    let series: Vec<Series> = plan
        .methods
        .iter()
        .zip(palette())
        .map(|(&m, color)| Series {
            name: m.name(),
            points: plan
                .phases
                .iter()
                .enumerate()
                .map(|(k, &p)| (k as f64, overall(m, p).max(1e-300).log10()))
                .collect(),
            color,
        })
        .collect();
    figures::line_chart(
        &out.join("mse-by-phase.png"),
        &format!("Expected MSE by phase ({})", phase_axis.join(", ")),
        "phase",
        "log10 expected MSE",
        &series,
        None,
        true,
    )?;
    let ray_methods = || plan.methods.iter().zip(palette()).filter(|(m, _)| m.spec().draws_rays());
    if plan.schedule == Schedule::UnannouncedChange {
        // Per-frame response around the unannounced change (Figure 10).
        let first = records.iter().filter(|r| r.phase == Phase::HiddenChange).map(|r| r.frame).min().unwrap_or(0);
        let first = first as f64;
        let series = per_frame_series(
            records,
            ray_methods(),
            |r| r.expected_mse,
            |f| (f + 4.0 >= first).then_some(f - first),
            |v| v,
        );
        return figures::line_chart(
            &out.join("hidden-change.png"),
            "Response to the unannounced geometry change (frame 0 = change)",
            "frames since the change",
            "expected MSE",
            &series,
            None,
            true,
        );
    }
    // E10, Figure 11: per-frame error and queries from the relight phase on.
    let first = records.iter().filter(|r| r.phase == Phase::Relight).map(|r| r.frame).min().unwrap_or(0) as f64;
    let mse = |r: &FrameRecord| r.expected_mse;
    let queries = |r: &FrameRecord| r.queries as f64 / VIEWPORT_RECEIVERS as f64;
    // (file, title, axis label, log scale, the value plotted)
    type Panel<'a> = (&'a str, &'a str, &'a str, bool, &'a dyn Fn(&FrameRecord) -> f64);
    let panels: [Panel; 2] = [
        (
            "known-motion.png",
            "E10 (Figure 11): expected MSE per frame; smooth from 36, jump 52, return 60",
            "log10 expected MSE",
            true,
            &mse,
        ),
        (
            "queries.png",
            "E10: physical queries per receiver per frame (budget 2); smooth from 36, jump 52, return 60",
            "queries per receiver",
            false,
            &queries,
        ),
    ];
    for (file, title, y_label, log, f) in panels {
        let y = |v: f64| if log { v.max(1e-300).log10() } else { v };
        let series = per_frame_series(records, plan.methods.iter().zip(palette()), f, |x| (x >= first).then_some(x), y);
        figures::line_chart(&out.join(file), title, "frame", y_label, &series, None, true)?;
    }
    Ok(())
}

/// Figure 8: the first scene's replicate-0 estimates, one column per preview frame, rows the
/// exact reference then each method in table order. Display clips negatives and applies the
/// sRGB curve; every metric is computed on the unclipped linear values.
fn previews(out: &Path, previews: &[renderer::study::Preview], plan: &StudyPlan) -> Result<()> {
    use datagen::image::from_grid;
    use renderer::schedule::{VIEW_COLS, VIEW_ROWS};
    let (rows, cols) = (VIEW_ROWS.len(), VIEW_COLS);
    let mut tiles = Vec::new();
    let frames = &plan.preview_frames;
    let find = |m: Method, f: usize| previews.iter().find(|p| p.method == m && p.frame == f);
    for &f in frames {
        let Some(any) = find(plan.methods[0], f) else { return Ok(()) };
        tiles.push(from_grid(&any.reference, rows, cols, 6));
    }
    for &m in &plan.methods {
        for &f in frames {
            let p = find(m, f).context("preview frame missing")?;
            tiles.push(from_grid(&p.estimates, rows, cols, 6));
        }
    }
    let schedule = plan.schedule.frames();
    let column_labels: Vec<String> = frames
        .iter()
        .map(|&f| schedule.get(f).map_or(format!("frame {f}"), |fr| format!("frame {f}\n{}", fr.phase.name())))
        .collect();
    let row_labels: Vec<String> = std::iter::once("exact reference".to_string())
        .chain(plan.methods.iter().map(|m| m.name().to_string()))
        .collect();
    figures::labelled_sheet(
        &out.join("previews.png"),
        &format!("{}: estimates of the first scene, replicate 0 (display: clipped, sRGB)", plan.name.to_uppercase()),
        &column_labels,
        &row_labels,
        &tiles,
    )?;
    let mut legend = format!(
        "previews.png: columns are frames {frames:?} of the first scene's replicate 0; rows top to bottom: exact reference"
    );
    for m in &plan.methods {
        legend += &format!(", {}", m.name());
    }
    legend += ". Display only: negatives clip to black, sRGB curve; metrics use unclipped linear RGB.\n";
    let mut md = std::fs::read_to_string(out.join("table.md"))?;
    md += &format!("\n{legend}");
    datagen::tensorfile::write_atomic(&out.join("table.md"), md.as_bytes(), true)?;
    Ok(())
}
