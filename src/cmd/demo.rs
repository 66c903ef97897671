use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use datagen::Scene;
use datagen::image::{contact_sheet, from_receiver_radiance};
use datagen::scene::{EMITTERS, RECEIVERS, Rgb};

/// A fast tour on the embedded prior: one scene it never saw (the first E8 scene by default),
/// its exact oracle visibility for all 2,048 x 36 terms, the prior's predictions for the same
/// terms, and what each would give as a plug-in image.
///
/// Prints the prior's Brier score and the plug-in radiance error against the exact image,
/// beside the constant predictor (the training mean visibility), and the time the prior took.
/// A plug-in image is biased wherever the prior is wrong; the renderer (`aureole study e8`,
/// when it lands) uses the prior only as a control corrected by fresh physical rays. With
/// --png, writes the exact, prior plug-in and constant plug-in images stacked top to bottom.
#[derive(clap::Args)]
pub struct Args {
    /// Scene id to show (default: the first E8 scene, outside every training split).
    #[arg(long, default_value_t = 100)]
    scene: u32,
    /// Prior checkpoint (default: the one embedded in the binary).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Also write the three images (exact / prior plug-in / constant plug-in) here.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Replace an existing --png file.
    #[arg(long)]
    force: bool,
}

fn add(acc: &mut Rgb, b: Rgb, w: f64) {
    (0..3).for_each(|c| acc[c] += w * b[c]);
}

pub fn run(a: Args) -> Result<()> {
    let t0 = Instant::now();
    let ck = super::checkpoint(a.checkpoint.as_deref())?;
    let p_const = ck.train_mean_visibility()?;
    let scene = Scene::generate(a.scene);
    scene.validate()?;
    let canonical = scene.canonical_spheres()?;
    let features: Vec<f64> = (0..RECEIVERS)
        .flat_map(|i| (0..EMITTERS).map(move |j| (i, j)))
        .flat_map(|(i, j)| scene.features(i, j, &canonical))
        .collect();
    let t_prior = Instant::now();
    let p = ck.predict(&features);
    let prior_ms = t_prior.elapsed().as_secs_f64() * 1e3;

    let (mut exact, mut plug, mut cons) =
        (vec![[0.0; 3]; RECEIVERS], vec![[0.0; 3]; RECEIVERS], vec![[0.0; 3]; RECEIVERS]);
    let (mut brier_p, mut brier_c, mut visible) = (0.0, 0.0, 0usize);
    let truth = scene.visibility();
    for i in 0..RECEIVERS {
        for j in 0..EMITTERS {
            let b = scene.unoccluded(i, j);
            let v = truth[i * EMITTERS + j] as u8 as f64;
            let pj = p[i * EMITTERS + j] as f64;
            visible += v as usize;
            brier_p += (pj - v).powi(2);
            brier_c += (p_const - v).powi(2);
            add(&mut exact[i], b, v);
            add(&mut plug[i], b, pj);
            add(&mut cons[i], b, p_const);
        }
    }
    let terms = (RECEIVERS * EMITTERS) as f64;
    let mse = |img: &[Rgb]| {
        img.iter().zip(&exact).map(|(a, e)| (0..3).map(|c| (a[c] - e[c]).powi(2)).sum::<f64>() / 3.0).sum::<f64>()
            / RECEIVERS as f64
    };
    println!("AUREOLE-R demo: scene {} (never used in training or selection)", scene.id);
    println!(
        "  {} receivers x {} emitters = {} terms; exact mean visibility {:.4}",
        RECEIVERS,
        EMITTERS,
        terms as usize,
        visible as f64 / terms
    );
    println!(
        "  prior {} ({} parameters, selected epoch {}), evaluated on all terms in {prior_ms:.2} ms",
        ck.metadata()["architecture"],
        ck.parameters(),
        ck.metadata().get("selected_epoch").map_or("?", |s| s)
    );
    println!("  {:<28} {:>10} {:>16}", "visibility predictor", "Brier", "plug-in MSE");
    println!("  {:<28} {:>10.5} {:>16.3e}", "neural prior (embedded)", brier_p / terms, mse(&plug));
    println!("  {:<28} {:>10.5} {:>16.3e}", format!("constant p = {p_const:.4}"), brier_c / terms, mse(&cons));
    println!("  plug-in images are biased wherever a prior is wrong; the renderer corrects them with fresh rays.");
    if let Some(png) = &a.png {
        let tiles: Vec<_> = [&exact, &plug, &cons].iter().map(|r| from_receiver_radiance(r, 8)).collect();
        let sheet = contact_sheet(&tiles, 1, 4);
        datagen::tensorfile::write_atomic(png, &sheet.to_png()?, a.force)?;
        println!("  picture: {} (exact / prior plug-in / constant plug-in, top to bottom)", png.display());
    }
    println!("done in {:.2}s", t0.elapsed().as_secs_f64());
    Ok(())
}
