use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use datagen::dataset::RAYS_PER_SCENE;
use datagen::{DatagenError, RayDataset, SceneRange, Shard, Split, SplitPlan, dataset_path};

/// Write labelled ray datasets: one safetensors file per split, `DIR/<family>-<split>.safetensors`
/// (`floor36-train.safetensors` for the paper's family).
///
/// Each row is a uniformly drawn (receiver, emitter) pair of one scene, without duplicates, with
/// its 16 prior features, its exact oracle label and signed clearance, and its scene, receiver
/// and emitter ids. The metadata records family, split, scene range, rays per scene, generator
/// version and a content checksum, which every loader verifies. The scene ranges default to
/// PROTOCOL §2 (train 0-47, val 48-55, test 56-63); custom ranges must stay disjoint from each
/// other and from the study and reserved ranges (100-107, 300-307, 400-411, 600-607, 900-999).
/// The same arguments always give byte-identical files.
///
/// Large sweeps run as array jobs: `--shard i/n` (0-based, e.g. `$SLURM_ARRAY_TASK_ID/8` or
/// `$JOB_COMPLETION_INDEX/8`) writes shard i of n of each split's scenes to
/// `floor36-<split>.shard-<i>-of-<n>.safetensors`; `--merge` then checks that all n shards are
/// there and writes `floor36-<split>.safetensors`, byte for byte the single run's file
/// (docs/SCALE-OUT.md has job files).
///
/// Your own scenes: `--scenes-dir DIR` labels the scene files in `DIR/train/`, `DIR/val/` and
/// `DIR/test/` (any sphere and emitter counts; each split's ids contiguous, no scene twice)
/// as the `files` family: `files-<split>.safetensors`, for `aureole train --family files`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene family to label: floor36 (the paper's, default) or varied (1-12 spheres,
    /// features from the 3 spheres nearest each ray). The files family is made with
    /// --scenes-dir.
    #[arg(long, value_enum, default_value_t = datagen::Family::Floor36)]
    family: datagen::Family,
    /// Label your own scene files: DIR/train/*.toml, DIR/val/*.toml and DIR/test/*.toml
    /// (docs/SCENES.md). The splits' ids come from the files.
    #[arg(long, conflicts_with_all = ["family", "train_ids", "val_ids", "test_ids", "shard", "merge"])]
    scenes_dir: Option<PathBuf>,
    /// Which split to write.
    #[arg(long, value_enum, default_value_t = SplitArg::All)]
    split: SplitArg,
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
    /// Write only shard `i/n` (0 <= i < n) of each split's scenes (an array job's part).
    #[arg(long, conflicts_with = "merge")]
    shard: Option<Shard>,
    /// Merge the shards in --out into each split's dataset file.
    #[arg(long)]
    merge: bool,
    /// Replace existing files.
    #[arg(long)]
    force: bool,
}

/// `--split`: one of the three splits, or all.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SplitArg {
    Train,
    Val,
    Test,
    All,
}

/// The file of shard `s` of a split in `dir`.
fn shard_path(dir: &std::path::Path, family: datagen::Family, split: Split, s: Shard) -> PathBuf {
    dir.join(format!("{family}-{split}.shard-{}-of-{}.safetensors", s.index, s.count))
}

/// The shards of `split` in `dir`: all `n` of one count, or an error naming what is missing.
fn find_shards(dir: &std::path::Path, family: datagen::Family, split: Split) -> Result<Vec<PathBuf>> {
    let prefix = format!("{family}-{split}.shard-");
    let mut counts = std::collections::BTreeSet::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if let Some(rest) = name.strip_prefix(&prefix).and_then(|r| r.strip_suffix(".safetensors"))
            && let Some((_, n)) = rest.split_once("-of-")
        {
            counts.insert(n.parse::<u32>().with_context(|| format!("{name}: not a shard file name"))?);
        }
    }
    let n = match counts.len() {
        0 => bail!("no shards of {split} in {} (write them with --shard i/n)", dir.display()),
        1 => *counts.first().expect("one"),
        _ => bail!("{} holds shards of {split} from different counts {counts:?}", dir.display()),
    };
    Ok((0..n).map(|i| shard_path(dir, family, split, Shard { index: i, count: n })).collect())
}

pub fn run(a: Args) -> Result<()> {
    let (family, plan, scene_dir) = match &a.scenes_dir {
        Some(d) => {
            let dir = datagen::scenedir::load(d)?;
            // Refused before anything is written: a split made and a later one refused would
            // leave part of the datasets behind.
            for s in Split::ALL {
                let part = dir.split(s);
                if let Some((_, f)) = part.scenes.iter().zip(&part.files).find(|(sc, _)| sc.spheres.is_empty()) {
                    bail!(
                        "{}: a scene without spheres has nothing for a prior to learn (every ray is visible); \
                         datasets need at least one sphere (rendering and the studies take it)",
                        f.display()
                    );
                }
            }
            (datagen::Family::Files, dir.plan, Some(dir))
        }
        None => {
            if a.family == datagen::Family::Files {
                bail!("the files family is made from scene files: pass --scenes-dir DIR");
            }
            (a.family, SplitPlan::new(a.train_ids.parse()?, a.val_ids.parse()?, a.test_ids.parse()?)?, None)
        }
    };
    let splits = match a.split {
        SplitArg::All => Split::ALL.to_vec(),
        SplitArg::Train => vec![Split::Train],
        SplitArg::Val => vec![Split::Val],
        SplitArg::Test => vec![Split::Test],
    };
    let most = datagen::dataset::max_terms(family);
    if a.rays_per_scene == 0 || a.rays_per_scene > most {
        anyhow::bail!("--rays-per-scene must be in 1..={most}");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let target = |s: Split| match a.shard {
        Some(sh) => shard_path(&a.out, family, s, sh),
        None => dataset_path(&a.out, family, s),
    };
    // Refuse before generating anything, so a refused run leaves no partial output.
    for &s in &splits {
        let p = target(s);
        if p.exists() && !a.force {
            return Err(DatagenError::Exists { path: p }.into());
        }
    }
    if a.merge {
        return merge(&a, &plan, &splits);
    }
    println!("{:<6} {:>8} {:>7} {:>8} {:>9} {:>8}  file", "split", "scenes", "ids", "rows", "mean vis", "time");
    for s in splits {
        let full: SceneRange = plan.range(s);
        let range = match a.shard {
            None => full,
            Some(sh) => match full.shard(sh) {
                Some(r) => r,
                None => {
                    println!("{:<6} shard {sh} of scenes {full} is empty (more shards than scenes)", s.name());
                    continue;
                }
            },
        };
        let t0 = Instant::now();
        let pb = super::progress(range.len() as u64, s.name());
        let d = match &scene_dir {
            Some(dir) => {
                let part = dir.split(s);
                RayDataset::from_scenes(family, s.name(), range, part.scenes.iter().cloned(), a.rays_per_scene, || {
                    pb.inc(1)
                })?
            }
            None => RayDataset::generate_family(family, s.name(), range, a.rays_per_scene, || pb.inc(1))?,
        };
        pb.finish_and_clear();
        let path = target(s);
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

/// `--merge`: every split's shards into its dataset file, checked against the split plan.
fn merge(a: &Args, plan: &SplitPlan, splits: &[Split]) -> Result<()> {
    for &s in splits {
        let t0 = Instant::now();
        let shards = find_shards(&a.out, a.family, s)?;
        let mut parts = Vec::new();
        for p in &shards {
            if !p.exists() {
                bail!("{} is missing: every shard of {s} must be written before merging", p.display());
            }
            parts.push(RayDataset::load(p, Some(s))?);
        }
        let d = RayDataset::merge(parts)?;
        if d.scenes != plan.range(s) || d.rays_per_scene != a.rays_per_scene {
            bail!(
                "the shards of {s} cover scenes {} with {} rays each, but this command asks for {} with {}",
                d.scenes,
                d.rays_per_scene,
                plan.range(s),
                a.rays_per_scene
            );
        }
        let path = dataset_path(&a.out, a.family, s);
        d.save(&path, a.force)?;
        println!(
            "{:<6} merged {} shards: {} rows, scenes {}, {:.2}s  {}",
            s.name(),
            shards.len(),
            d.rows(),
            d.scenes,
            t0.elapsed().as_secs_f64(),
            path.display()
        );
    }
    Ok(())
}
