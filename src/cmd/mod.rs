//! One module per subcommand; shared terminal helpers live here.

pub mod datagen;
pub mod demo;
pub mod eval;
pub mod heads;
pub mod physical;
pub mod render;
pub mod report;
pub mod reproduce;
pub mod scene;
pub mod sphere_counts;
pub mod study;
pub mod train;
pub mod transfer;
pub mod witness;

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar on stderr (hidden automatically when stderr is not a terminal).
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>10} [{bar:40}] {pos}/{len} {msg} ({elapsed})")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// The dataset of `family`'s `split` over `range`: loaded (and verified) from `dir` when
/// given, else generated in memory; both give identical rows.
pub fn dataset(
    dir: Option<&std::path::Path>,
    family: ::datagen::Family,
    split: ::datagen::Split,
    range: ::datagen::SceneRange,
    rays: usize,
) -> anyhow::Result<::datagen::RayDataset> {
    match dir {
        Some(d) => {
            let path = ::datagen::dataset_path(d, family, split);
            let ds = ::datagen::RayDataset::load(&path, Some(split))?;
            if ds.family != family {
                anyhow::bail!("{} holds {} scenes, but this run needs {family}", path.display(), ds.family);
            }
            if ds.scenes != range || ds.rays_per_scene != rays {
                anyhow::bail!(
                    "{} covers scenes {} with {} rays each, but this run needs {} with {}",
                    path.display(),
                    ds.scenes,
                    ds.rays_per_scene,
                    range,
                    rays
                );
            }
            Ok(ds)
        }
        None => Ok(::datagen::RayDataset::generate_family(family, split.name(), range, rays, || {})?),
    }
}

/// The prior at `path`, or the default embedded in the binary.
pub fn checkpoint(path: Option<&std::path::Path>) -> anyhow::Result<infer::Checkpoint> {
    Ok(match path {
        // A head checkpoint (future-teacher, counterfactual) is refused with what it is.
        Some(p) => infer::Checkpoint::load(p)?.expect_head(
            p,
            infer::Head::VisibilityPrior,
            ::datagen::scene::FEATURE_NAMES.len(),
        )?,
        None => crate::embedded::prior()?,
    })
}

/// Rows as CSV (header from the field names), written atomically, replacing `path`.
pub fn write_csv<T: serde::Serialize>(path: &std::path::Path, rows: &[T]) -> anyhow::Result<()> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    for r in rows {
        csv.serialize(r)?;
    }
    ::datagen::tensorfile::write_atomic(path, &csv.into_inner()?, true)?;
    Ok(())
}
