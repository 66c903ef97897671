use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use datagen::{SceneRange, Split, SplitPlan};
use train::{Augment, Backend, TrainConfig, TrainingData};

use crate::figures::{self, Marker, Series};

/// Train a visibility prior (16-48-48-1 by default) with burn, choosing the checkpoint of the
/// epoch with the lowest validation BCE.
///
/// Presets: `paper` is E7 as published (48 training scenes, the labelled rays as they are,
/// 40 epochs); `improved` (the shipped default) adds the oracle's exact reflection symmetries as
/// augmentation (x/y reflections and sphere-slot orders, 24 variants per labelled ray). Any field of a preset can be overridden. The test split is never used for
/// choice; it is scored once, afterwards, with the constant predictor beside it.
///
/// Writes into --out: `checkpoint.safetensors`, `curve.csv` (per-epoch train BCE, validation BCE
/// and Brier), `curve.png` (the curve with the selected epoch marked), and `run.json`. While
/// running, `state/` holds the last completed epoch: run the same command again after an
/// interruption and it resumes there, giving the same checkpoint bytes as an uninterrupted run.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory for the run.
    #[arg(long)]
    out: PathBuf,
    /// Recipe to start from.
    #[arg(long, value_enum, default_value_t = Preset::Improved)]
    preset: Preset,
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long)]
    epochs: Option<usize>,
    #[arg(long)]
    batch_size: Option<usize>,
    #[arg(long)]
    learning_rate: Option<f64>,
    /// Hidden widths, comma-separated (e.g. 48,48).
    #[arg(long, value_delimiter = ',')]
    hidden: Option<Vec<usize>>,
    /// none, reflections (4 variants per row) or symmetries (reflections x 6 sphere-slot orders).
    #[arg(long, value_enum)]
    augment: Option<Augment>,
    /// flex (default), ndarray, or wgpu (needs the `wgpu` cargo feature).
    #[arg(long, value_enum)]
    backend: Option<Backend>,
    /// Training scene ids (inclusive a-b); must not overlap validation, test or study ranges.
    #[arg(long)]
    train_ids: Option<String>,
    #[arg(long)]
    val_ids: Option<String>,
    /// Test scene ids scored after training.
    #[arg(long, default_value = "56-63")]
    test_ids: String,
    #[arg(long)]
    rays_per_scene: Option<usize>,
    /// Scene family of the datasets: floor36 (the paper's, default), varied (1-12 spheres,
    /// features from the 3 spheres nearest each ray) or files (your own scene files, labelled by
    /// `aureole datagen --scenes-dir`; pass --data and the ids it printed).
    #[arg(long, value_enum, default_value_t = datagen::Family::Floor36)]
    family: datagen::Family,
    /// Read datasets from this directory (written by `aureole datagen`) instead of generating
    /// them in memory; they are verified and must match the requested scene ranges.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Discard an existing run (outputs and resume state) in --out and start over.
    #[arg(long)]
    force: bool,
    /// Train an extra head instead of the prior: `future-teacher` trains the privileged
    /// teacher and the distilled and hard-label causal students of PROTOCOL §5.1 into --out
    /// (presets and overrides above do not apply); `counterfactual` trains the counterfactual
    /// head (prior features plus the frozen anchor's evidence, several branches per snapshot).
    #[arg(long, value_enum)]
    head: Option<ExtraHead>,
    /// Stop after this many epochs, keeping resume state (to test interruption).
    #[arg(long, hide = true)]
    stop_after_epoch: Option<usize>,
}

/// The recipes `--preset` starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// E7 as published: 48 scenes, the labelled rays as they are, 40 epochs.
    Paper,
    /// The shipped default: exact symmetry augmentation, batches of 1,024.
    Improved,
}

/// The extra heads `--head` trains instead of the prior.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExtraHead {
    /// The privileged future teacher and the distilled and hard-label causal students.
    FutureTeacher,
    /// The counterfactual head.
    Counterfactual,
}

pub fn config_from(a: &Args) -> Result<TrainConfig> {
    let mut c = match a.preset {
        Preset::Paper => TrainConfig::paper(),
        Preset::Improved => TrainConfig::improved(),
    };
    if let Some(v) = a.seed {
        c.seed = v;
    }
    if let Some(v) = a.epochs {
        c.epochs = v;
    }
    if let Some(v) = a.batch_size {
        c.batch_size = v;
    }
    if let Some(v) = a.learning_rate {
        c.learning_rate = v;
    }
    if let Some(v) = &a.hidden {
        c.hidden = v.clone();
    }
    if let Some(v) = a.augment {
        c.augment = v;
    }
    if let Some(v) = a.backend {
        c.backend = v;
    }
    if let Some(v) = &a.train_ids {
        c.train_ids = v.parse()?;
    }
    if let Some(v) = &a.val_ids {
        c.val_ids = v.parse()?;
    }
    if let Some(v) = a.rays_per_scene {
        c.rays_per_scene = v;
    }
    c.family = a.family;
    Ok(c)
}

/// Everything one training run leaves on disk, and its summary.
/// `run.json`: what a finished run reports, written by `aureole train` and read back by the E7
/// study. Keys are written sorted (through `serde_json::Value`), as every `run.json` so far.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct RunReport {
    pub config: TrainConfig,
    pub command: String,
    pub architecture: String,
    pub parameters: usize,
    pub selected_epoch: usize,
    pub epochs: usize,
    pub train_seconds: f64,
    pub epochs_run_in_last_process: usize,
    pub train_rows: usize,
    pub train_mean_visibility: f64,
    /// Scores of the selected epoch on the validation split.
    pub validation: ValidationScores,
    pub test: infer::metrics::Scores,
    pub test_constant: infer::metrics::Scores,
    /// `Checkpoint::content_sha256` of the run's checkpoint.
    pub checkpoint_sha256: String,
}

#[derive(serde::Serialize, serde::Deserialize)]
pub struct ValidationScores {
    pub bce: f64,
    pub brier: f64,
}

impl RunReport {
    /// Read a run directory's `run.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("run.json");
        let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_slice(&bytes).with_context(|| format!("{} is not a run report", path.display()))
    }
}

/// One row of `curve.csv`. Every column is parsed, so a damaged file is refused, though E7's
/// figure reads only the epoch, the validation BCE and the selection mark.
#[derive(serde::Deserialize)]
#[allow(dead_code)]
pub struct CurveRow {
    pub epoch: usize,
    pub train_bce: f64,
    pub val_bce: f64,
    pub val_brier: f64,
    pub seconds: f64,
    /// 1 on the epoch validation chose.
    pub selected: u8,
}

/// Read a run directory's `curve.csv` by its column names.
pub fn read_curve(dir: &Path) -> Result<Vec<CurveRow>> {
    let path = dir.join("curve.csv");
    let mut r = csv::Reader::from_path(&path).with_context(|| format!("cannot read {}", path.display()))?;
    r.deserialize().map(|row| row.with_context(|| format!("{}: a bad row", path.display()))).collect()
}

pub struct Finished {
    pub outcome: train::RunOutcome,
    pub test: infer::metrics::Scores,
    pub test_constant: infer::metrics::Scores,
}

/// Run (or resume) one training run into `out`; used by `train` and by the E7 study.
pub fn run_into(
    c: &TrainConfig,
    test_ids: SceneRange,
    data_dir: Option<&Path>,
    out: &Path,
    force: bool,
    stop_after: Option<usize>,
    quiet: bool,
) -> Result<Option<Finished>> {
    let plan = SplitPlan::new(c.train_ids, c.val_ids, test_ids)?;
    let ck_path = out.join("checkpoint.safetensors");
    let state = out.join("state");
    if force {
        for f in ["checkpoint.safetensors", "curve.csv", "curve.png", "run.json"] {
            let _ = std::fs::remove_file(out.join(f));
        }
        let _ = std::fs::remove_dir_all(&state);
    } else if ck_path.exists() {
        bail!("{} already holds a finished run (pass --force to train again)", out.display());
    }
    std::fs::create_dir_all(&state).with_context(|| format!("cannot create {}", state.display()))?;

    let train_ds = super::dataset(data_dir, c.family, Split::Train, plan.range(Split::Train), c.rays_per_scene)?;
    let val_ds = super::dataset(data_dir, c.family, Split::Val, plan.range(Split::Val), c.rays_per_scene)?;
    let test_ds = super::dataset(data_dir, c.family, Split::Test, plan.range(Split::Test), c.rays_per_scene)?;
    let data = TrainingData::new(&train_ds, &val_ds, c.augment);

    let pb = super::progress(c.epochs as u64, "epochs");
    if quiet {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let outcome = train::train(c, &data, Some(&state), stop_after, |r, best| {
        pb.set_position(r.epoch as u64);
        pb.set_message(format!("train {:.4} val {:.4} (best epoch {best})", r.train_bce, r.val_bce));
    })?;
    pb.finish_and_clear();
    let Some(outcome) = outcome else {
        return Ok(None);
    };

    let ck = &outcome.checkpoint;
    let test = infer::metrics::score(&ck.predict(&test_ds.features), &test_ds.label);
    let constant = vec![data.train_mean_visibility as f32; test_ds.rows()];
    let test_constant = infer::metrics::score(&constant, &test_ds.label);

    // The checkpoint is written last: it is the commit marker of a finished run. An
    // interruption before it leaves the resume state, and the next run finishes from there.
    write_curve(out, &outcome)?;
    let selected = &outcome.curve[outcome.selected_epoch - 1];
    let report = RunReport {
        config: c.clone(),
        command: c.command(),
        architecture: ck.metadata()["architecture"].clone(),
        parameters: ck.parameters(),
        selected_epoch: outcome.selected_epoch,
        epochs: c.epochs,
        train_seconds: outcome.train_seconds,
        epochs_run_in_last_process: outcome.epochs_run_here,
        train_rows: data.train.rows(),
        train_mean_visibility: data.train_mean_visibility,
        validation: ValidationScores { bce: selected.val_bce, brier: selected.val_brier },
        test: test.clone(),
        test_constant: test_constant.clone(),
        checkpoint_sha256: ck.content_sha256(),
    };
    let sorted = serde_json::to_value(&report)?;
    datagen::tensorfile::write_atomic(&out.join("run.json"), serde_json::to_string_pretty(&sorted)?.as_bytes(), true)?;
    ck.save(&ck_path, true)?;
    std::fs::remove_dir_all(&state).ok();
    Ok(Some(Finished { outcome, test, test_constant }))
}

fn write_curve(out: &Path, o: &train::RunOutcome) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["epoch", "train_bce", "val_bce", "val_brier", "seconds", "selected"])?;
    for r in &o.curve {
        w.write_record([
            r.epoch.to_string(),
            format!("{:.9}", r.train_bce),
            format!("{:.9}", r.val_bce),
            format!("{:.9}", r.val_brier),
            format!("{:.4}", r.seconds),
            ((r.epoch == o.selected_epoch) as u8).to_string(),
        ])?;
    }
    datagen::tensorfile::write_atomic(&out.join("curve.csv"), &w.into_inner()?, true)?;
    let pts = |f: fn(&train::EpochRecord) -> f64| o.curve.iter().map(|r| (r.epoch as f64, f(r))).collect();
    figures::line_chart(
        &out.join("curve.png"),
        "Prior training: binary cross-entropy per epoch",
        "epoch",
        "BCE (nats)",
        &[
            Series { name: "train (mean over epoch)", points: pts(|r| r.train_bce), color: figures::BLUE },
            Series { name: "validation", points: pts(|r| r.val_bce), color: figures::ORANGE },
        ],
        Some(Marker { x: o.selected_epoch as f64, label: &format!("selected epoch {}", o.selected_epoch) }),
        true,
    )
}

pub fn run(a: Args) -> Result<()> {
    if a.head.is_some() && !a.family.is_floor36() {
        bail!("--head trains on floor36 motion sequences only; --family {} is for the prior", a.family);
    }
    match a.head {
        None => {}
        Some(ExtraHead::FutureTeacher) => {
            if a.out.join(train::heads::FutureHead::Teacher.file()).exists() && !a.force {
                bail!("{} already holds future-teacher heads (pass --force to train again)", a.out.display());
            }
            super::heads::train_future(&a.out, true, false)?;
            return Ok(());
        }
        Some(ExtraHead::Counterfactual) => {
            if a.out.join(train::heads::COUNTERFACTUAL_FILE).exists() && !a.force {
                bail!("{} already holds a counterfactual head (pass --force to train again)", a.out.display());
            }
            super::heads::train_counterfactual(&a.out, true, false)?;
            return Ok(());
        }
    }
    let c = config_from(&a)?;
    let test_ids: SceneRange = a.test_ids.parse()?;
    let resuming = a.out.join("state").join("state.safetensors").exists() && !a.force;
    if resuming {
        eprintln!("resuming the run in {}", a.out.display());
    }
    let Some(f) = run_into(&c, test_ids, a.data.as_deref(), &a.out, a.force, a.stop_after_epoch, false)? else {
        println!(
            "stopped after epoch {} as asked; run the same command again to resume",
            a.stop_after_epoch.unwrap_or(0)
        );
        return Ok(());
    };
    let o = &f.outcome;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{} prior ({} parameters), backend {}, seed {}",
        o.checkpoint.metadata()["architecture"],
        o.checkpoint.parameters(),
        c.backend.name(),
        c.seed
    )?;
    writeln!(
        out,
        "selected epoch {} of {} (lowest validation BCE {:.6})",
        o.selected_epoch,
        c.epochs,
        o.curve[o.selected_epoch - 1].val_bce
    )?;
    writeln!(out, "training time {:.2}s ({} epochs in this process)", o.train_seconds, o.epochs_run_here)?;
    writeln!(
        out,
        "test ({}): Brier {:.6} vs constant {:.6}; BCE {:.6} vs {:.6}",
        test_ids, f.test.brier, f.test_constant.brier, f.test.bce, f.test_constant.bce
    )?;
    writeln!(out, "wrote {}/{{checkpoint.safetensors, curve.csv, curve.png, run.json}}", a.out.display())?;
    Ok(())
}
