use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use datagen::dataset::RAYS_PER_SCENE;
use datagen::{DatagenError, RayDataset, SceneRange, Split, SplitPlan, dataset_path};

/// Write labelled ray datasets: one safetensors file per split, `DIR/floor36-<split>.safetensors`.
///
/// Each row is a uniformly drawn (receiver, emitter) pair of one scene, without duplicates, with
/// its 16 prior features, its exact oracle label and signed clearance, and its scene, receiver
/// and emitter ids. The metadata records family, split, scene range, rays per scene, generator
/// version and a content checksum, which every loader verifies. The scene ranges default to
/// PROTOCOL §2 (train 0-47, val 48-55, test 56-63); custom ranges must stay disjoint from each
/// other and from the study and reserved ranges (100-107, 300-307, 400-411, 600-607, 900-999).
/// The same arguments always give byte-identical files.
#[derive(clap::Args)]
pub struct Args {
    /// Which split to write: train, val, test, or all.
    #[arg(long, default_value = "all")]
    split: String,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Scene ids of the training split, inclusive (`a-b`).
    #[arg(long, default_value = "0-47")]
    train_ids: String,
    /// Scene ids of the validation split (checkpoint choice), inclusive.
    #[arg(long, default_value = "48-55")]
    val_ids: String,
    /// Scene ids of the test split, inclusive.
    #[arg(long, default_value = "56-63")]
    test_ids: String,
    /// Labelled rays per scene (distinct pairs out of 2,048 x 36).
    #[arg(long, default_value_t = RAYS_PER_SCENE)]
    rays_per_scene: usize,
    /// Replace existing files.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> Result<()> {
    let plan = SplitPlan::new(a.train_ids.parse()?, a.val_ids.parse()?, a.test_ids.parse()?)?;
    let splits = match a.split.as_str() {
        "all" => Split::ALL.to_vec(),
        s => vec![Split::parse(s)?],
    };
    if a.rays_per_scene == 0 || a.rays_per_scene > datagen::scene::TERMS {
        anyhow::bail!("--rays-per-scene must be in 1..={}", datagen::scene::TERMS);
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    // Refuse before generating anything, so a refused run leaves no partial output.
    for &s in &splits {
        let p = dataset_path(&a.out, s);
        if p.exists() && !a.force {
            return Err(DatagenError::Exists { path: p }.into());
        }
    }
    println!("{:<6} {:>8} {:>7} {:>8} {:>9} {:>8}  file", "split", "scenes", "ids", "rows", "mean vis", "time");
    for s in splits {
        let range: SceneRange = plan.range(s);
        let t0 = Instant::now();
        let pb = super::progress(range.len() as u64, s.name());
        let d = RayDataset::generate(s.name(), range, a.rays_per_scene, || pb.inc(1))?;
        pb.finish_and_clear();
        let path = dataset_path(&a.out, s);
        d.save(&path, a.force)?;
        println!(
            "{:<6} {:>8} {:>7} {:>8} {:>9.4} {:>7.2}s  {}",
            s.name(),
            range.len(),
            range.to_string(),
            d.rows(),
            d.mean_visibility(),
            t0.elapsed().as_secs_f64(),
            path.display()
        );
    }
    Ok(())
}
