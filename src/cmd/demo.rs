use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use datagen::scene::{EMITTERS, RECEIVERS, luminance};
use datagen::{RayDataset, Scene, SceneRange};

/// A fast tour of the stack on one scene: exact oracle labels and the direct-light picture.
#[derive(clap::Args)]
pub struct Args {
    /// Scene id to show (default: the first E8 scene).
    #[arg(long, default_value_t = 100)]
    scene: u32,
    /// Also write the scene's direct-light picture here.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Replace an existing --png file.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let scene = Scene::generate(a.scene);
    scene.validate()?;
    let labels = RayDataset::generate("demo", SceneRange::new(a.scene, a.scene)?, 1536, || {})?;
    let mean_lum = (0..RECEIVERS).map(|i| luminance(scene.radiance(i))).sum::<f64>() / RECEIVERS as f64;
    println!("scene {}: {} receivers x {} emitters, 3 spheres", scene.id, RECEIVERS, EMITTERS);
    println!("  oracle: mean visibility of 1,536 labelled rays {:.4}", labels.mean_visibility());
    println!("  exact mean receiver luminance {mean_lum:.4} (unoccluded scenes are scaled to 0.5 per channel)");
    if let Some(png) = &a.png {
        let img = datagen::image::render(&scene, 8, true);
        datagen::tensorfile::write_atomic(png, &img.to_png()?, a.force)?;
        println!("  picture: {} ({} x {} px)", png.display(), img.width, img.height);
    }
    println!("done in {:.2}s", t0.elapsed().as_secs_f64());
    Ok(())
}
