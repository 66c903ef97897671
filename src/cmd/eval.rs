use std::path::PathBuf;

use anyhow::Result;
use datagen::{SceneRange, Split, SplitPlan};
use infer::metrics::{Scores, score};

/// Score a prior checkpoint on a split against the constant predictor.
///
/// Reports BCE, Brier, accuracy, expected calibration error and a reliability table (10 bins of
/// predicted probability, observed visible frequency). The constant predictor is the
/// checkpoint's own training-split mean visibility. Without --checkpoint, the embedded default
/// prior is scored.
#[derive(clap::Args)]
pub struct Args {
    /// Checkpoint file (default: the prior embedded in this binary).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Which split's scenes to score.
    #[arg(long, value_enum, default_value_t = Split::Test)]
    split: Split,
    /// Scene family of the split's scenes: floor36 (the paper's, default), varied (1-12 spheres,
    /// features from the 3 spheres nearest each ray) or files (your own scene files, labelled by
    /// `aureole datagen --scenes-dir`: pass --data; the split's ids and rays are the file's).
    #[arg(long, value_enum, default_value_t = datagen::Family::Floor36)]
    family: datagen::Family,
    /// Read the split's dataset from this directory instead of generating it.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Also write the scores as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Replace an existing --json file.
    #[arg(long)]
    force: bool,
}

fn row(name: &str, s: &Scores) {
    println!("{name:<10} {:>10.6} {:>10.6} {:>9.4} {:>8.4}", s.bce, s.brier, s.accuracy, s.ece);
}

pub fn run(a: Args) -> Result<()> {
    let ck = super::checkpoint(a.checkpoint.as_deref())?;
    let split = a.split;
    let m = ck.metadata();
    let range: SceneRange = match split {
        Split::Train => m.get("train_scene_ids").map(|s| s.parse()).transpose()?,
        Split::Val => m.get("val_scene_ids").map(|s| s.parse()).transpose()?,
        Split::Test => None,
    }
    .unwrap_or_else(|| SplitPlan::default().range(split));
    let p_const = ck.train_mean_visibility()?;
    let ds = if a.family == datagen::Family::Files {
        // A user's scene files: the dataset says which ids and how many rays it labelled.
        let Some(dir) = a.data.as_deref() else {
            anyhow::bail!("--family files scores datasets made by `aureole datagen --scenes-dir`: pass --data DIR");
        };
        let path = datagen::dataset_path(dir, a.family, split);
        let ds = datagen::RayDataset::load(&path, Some(split))?;
        if ds.family != a.family {
            anyhow::bail!("{} holds {} scenes, not files", path.display(), ds.family);
        }
        ds
    } else {
        super::dataset(a.data.as_deref(), a.family, split, range, datagen::dataset::RAYS_PER_SCENE)?
    };
    let range = ds.scenes;
    let prior = score(&ck.predict(&ds.features), &ds.label);
    let constant = score(&vec![p_const as f32; ds.rows()], &ds.label);
    println!(
        "{} prior on {} (scenes {}, {} rays); constant = training mean visibility {:.4}",
        m["architecture"],
        split,
        range,
        ds.rows(),
        p_const
    );
    println!("{:<10} {:>10} {:>10} {:>9} {:>8}", "predictor", "BCE", "Brier", "accuracy", "ECE");
    row("prior", &prior);
    row("constant", &constant);
    println!("Brier reduction vs constant: {:.1}%", 100.0 * (1.0 - prior.brier / constant.brier));
    println!("reliability (prior): bin, mean predicted, observed frequency, rays");
    for (k, (mp, fy, c)) in prior.reliability.iter().enumerate() {
        if *c > 0 {
            println!("  [{:.1}, {:.1})  {mp:.3}  {fy:.3}  {c}", k as f64 / 10.0, (k + 1) as f64 / 10.0);
        }
    }
    if let Some(j) = a.json {
        let v = serde_json::json!({"split": split.name(), "scene_ids": range.to_string(), "prior": prior, "constant": constant, "constant_p": p_const, "checkpoint_sha256": ck.content_sha256()});
        datagen::tensorfile::write_atomic(&j, serde_json::to_string_pretty(&v)?.as_bytes(), a.force)?;
    }
    Ok(())
}
