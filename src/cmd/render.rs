use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use datagen::image::{from_grid, from_receiver_radiance};
use datagen::scene::{COLS, ROWS, Rgb};
use datagen::tensorfile::write_atomic;
use renderer::methods::Method;
use renderer::render::{FrameSummary, MAX_BUDGET, MAX_FRAMES, RenderConfig, SceneRender, Timing, render};

/// Render your own scene with the certified renderer and see what each method trades.
///
/// Loads a scene file (docs/SCENES.md; `aureole scene --id N --export s.toml` writes one to
/// start from) or a generated scene (--id), renders every receiver for --frames frames in a
/// row (frame 0 cold, later frames revisit the unchanged scene, where memories and certificates
/// pay off) with each chosen method at --budget physical rays per receiver, and compares each
/// estimate with the exact reference. Prints, per method, the batch time, queries per receiver,
/// the expected MSE (the exact conditional risk R2, or C2's path estimate above budget 2) and
/// the largest error against the reference, for the cold and the last frame.
///
/// Writes into --out: reference.{png,exr} and <method>.{png,exr} (the last frame's estimate;
/// PNG tone-mapped for viewing, OpenEXR with the linear values), comparison.png (every
/// estimate beside its error), frames.csv (every method and frame; the same bytes for the same
/// scene, settings and seed), timings.csv (batch times) and render.json (settings and both
/// tables, stable keys). Existing files are refused unless --force.
#[derive(clap::Args)]
pub struct Args {
    /// A scene file (TOML, docs/SCENES.md).
    #[arg(long, conflicts_with = "id", required_unless_present = "id")]
    scene: Option<PathBuf>,
    /// A generated floor36 scene instead of a file.
    #[arg(long)]
    id: Option<u32>,
    /// Methods, comma-separated (names as in the study tables, `-` or `_`), or `all`.
    #[arg(long, default_value = "all", value_parser = parse_methods)]
    method: MethodList,
    /// Physical rays per receiver and frame.
    #[arg(long, default_value_t = 2)]
    budget: usize,
    /// Frames in a row over the unchanged scene (the first one cold).
    #[arg(long, default_value_t = 3)]
    frames: usize,
    /// Visibility prior checkpoint (default: the one embedded in the binary).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Keys the common random numbers (the same uniforms for every method).
    #[arg(long, default_value = "aureole/render")]
    seed: String,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Pixels per receiver cell in the PNGs.
    #[arg(long, default_value_t = 8)]
    scale: usize,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
}

/// The parsed `--method` value.
#[derive(Clone, Debug)]
pub struct MethodList(Vec<Method>);

fn parse_methods(s: &str) -> Result<MethodList, String> {
    if s.trim() == "all" {
        return Ok(MethodList(Method::ALL.to_vec()));
    }
    let mut out = Vec::new();
    for name in s.split(',').map(str::trim) {
        let m = Method::parse(&name.replace('-', "_")).ok_or_else(|| {
            let known: Vec<_> = Method::ALL.iter().map(|m| m.name().replace('_', "-")).collect();
            format!("unknown method {name:?}; known: all, {}", known.join(", "))
        })?;
        if out.contains(&m) {
            return Err(format!("method {name:?} is listed twice"));
        }
        out.push(m);
    }
    Ok(MethodList(out))
}

/// What was rendered, saved beside the tables.
#[derive(serde::Serialize)]
struct Settings<'a> {
    scene_id: u32,
    scene_file: Option<&'a Path>,
    budget: usize,
    frames: usize,
    seed: &'a str,
    receivers: usize,
    emitters: usize,
    spheres: usize,
    prior_seconds: f64,
}

#[derive(serde::Serialize)]
struct RenderJson<'a> {
    settings: Settings<'a>,
    frames: &'a [FrameSummary],
    timings: &'a [Timing],
}

/// The linear values of a receiver-grid image as a 32-bit float OpenEXR file (x = column,
/// y = row, as in the PNGs).
fn exr_bytes(radiance: &[Rgb]) -> Result<Vec<u8>> {
    use exr::prelude::*;
    anyhow::ensure!(radiance.len() == ROWS * COLS, "{} receivers for a {ROWS} x {COLS} image", radiance.len());
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let v = radiance[y * COLS + x];
        (v[0] as f32, v[1] as f32, v[2] as f32)
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_channels((COLS, ROWS), channels).write().to_buffered(&mut bytes).context("encoding OpenEXR")?;
    Ok(bytes.into_inner())
}

fn file_stem(m: Method) -> String {
    m.name().replace('_', "-")
}

pub fn run(a: Args) -> Result<()> {
    if !(1..=64).contains(&a.scale) {
        bail!("--scale must be in 1..=64");
    }
    if !(1..=MAX_BUDGET).contains(&a.budget) {
        bail!("--budget must be in 1..={MAX_BUDGET}");
    }
    if !(1..=MAX_FRAMES).contains(&a.frames) {
        bail!("--frames must be in 1..={MAX_FRAMES}");
    }
    let scene = match (&a.scene, a.id) {
        (Some(f), _) => datagen::scenefile::load(f)?,
        (None, Some(id)) => datagen::Scene::generate(id),
        (None, None) => bail!("give --scene FILE or --id N"),
    };
    let methods = a.method.0.clone();
    // Every output path, checked before anything is written: a refused run writes nothing.
    let mut outputs: Vec<PathBuf> =
        ["reference.png", "reference.exr", "comparison.png", "frames.csv", "timings.csv", "render.json"]
            .iter()
            .map(|f| a.out.join(f))
            .collect();
    for &m in &methods {
        outputs.push(a.out.join(format!("{}.png", file_stem(m))));
        outputs.push(a.out.join(format!("{}.exr", file_stem(m))));
    }
    if !a.force
        && let Some(p) = outputs.iter().find(|p| std::fs::symlink_metadata(p).is_ok())
    {
        bail!("{} already exists (pass --force to replace the render's files)", p.display());
    }

    let prior = super::checkpoint(a.checkpoint.as_deref())?;
    let p_const = prior.train_mean_visibility()?;
    let counterfactual = methods
        .contains(&Method::CertificateEliminationCf)
        .then(crate::embedded::counterfactual)
        .transpose()?
        .map(Arc::new);
    let cfg = RenderConfig {
        methods: methods.clone(),
        budget: a.budget,
        frames: a.frames,
        sampling_seed: a.seed.clone(),
        counterfactual,
    };
    let pb = super::progress((methods.len() * a.frames) as u64, "render");
    let out: SceneRender = render(&scene, &cfg, &prior, p_const, || pb.inc(1))?;
    pb.finish_and_clear();

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    write_atomic(&a.out.join("reference.png"), &from_receiver_radiance(&out.reference, a.scale).to_png()?, true)?;
    write_atomic(&a.out.join("reference.exr"), &exr_bytes(&out.reference)?, true)?;
    let mut tiles = vec![
        from_receiver_radiance(&out.reference, a.scale / 2 + 1),
        from_grid(&vec![[0.0; 3]; out.reference.len()], ROWS, COLS, a.scale / 2 + 1),
    ];
    let mut labels = vec!["exact reference".to_string()];
    for mr in &out.methods {
        let stem = file_stem(mr.method);
        write_atomic(
            &a.out.join(format!("{stem}.png")),
            &from_receiver_radiance(&mr.estimate, a.scale).to_png()?,
            true,
        )?;
        write_atomic(&a.out.join(format!("{stem}.exr")), &exr_bytes(&mr.estimate)?, true)?;
        let error: Vec<Rgb> = mr
            .estimate
            .iter()
            .zip(&out.reference)
            .map(|(y, r)| std::array::from_fn(|c| 4.0 * (y[c] - r[c]).abs()))
            .collect();
        tiles.push(from_receiver_radiance(&mr.estimate, a.scale / 2 + 1));
        tiles.push(from_grid(&error, ROWS, COLS, a.scale / 2 + 1));
        labels.push(stem);
    }
    crate::figures::labelled_sheet(
        &a.out.join("comparison.png"),
        &format!("scene {}: last frame ({} of {}), budget {}", scene.id, a.frames, a.frames, a.budget),
        &["estimate".to_string(), "|error| x 4".to_string()],
        &labels,
        &tiles,
    )?;
    let rows: Vec<FrameSummary> = out.methods.iter().flat_map(|m| m.frames.iter().cloned()).collect();
    super::write_csv(&a.out.join("frames.csv"), &rows)?;
    let timings: Vec<Timing> = out.methods.iter().flat_map(|m| m.timings.iter().cloned()).collect();
    super::write_csv(&a.out.join("timings.csv"), &timings)?;
    let json = RenderJson {
        settings: Settings {
            scene_id: scene.id,
            scene_file: a.scene.as_deref(),
            budget: a.budget,
            frames: a.frames,
            seed: &a.seed,
            receivers: out.reference.len(),
            emitters: scene.emitters.len(),
            spheres: scene.spheres.len(),
            prior_seconds: out.prior_seconds,
        },
        frames: &rows,
        timings: &timings,
    };
    write_atomic(&a.out.join("render.json"), &serde_json::to_vec_pretty(&json)?, true)?;

    let receivers = out.reference.len() as f64;
    println!(
        "scene {}: {} receivers x {} emitters, {} spheres; budget {} rays per receiver; prior evaluated in {:.1} ms",
        scene.id,
        out.reference.len(),
        scene.emitters.len(),
        scene.spheres.len(),
        a.budget,
        out.prior_seconds * 1e3
    );
    let last = a.frames - 1;
    println!(
        "{:<36} {:>9} {:>9} {:>8} {:>8} {:>11} {:>11} {:>6}",
        "method",
        "ms cold",
        format!("ms f{last}"),
        "q/r cold",
        format!("q/r f{last}"),
        format!("E[MSE] f{last}"),
        format!("max|e| f{last}"),
        "false"
    );
    for mr in &out.methods {
        let (c, l) = (&mr.frames[0], &mr.frames[last]);
        let (tc, tl) = (&mr.timings[0], &mr.timings[last]);
        let false_accepts: u64 = mr.frames.iter().map(|f| f.false_accepts).sum();
        println!(
            "{:<36} {:>9.2} {:>9.2} {:>8.3} {:>8.3} {:>11.3e} {:>11.3e} {:>6}",
            file_stem(mr.method),
            tc.batch_us / 1e3,
            tl.batch_us / 1e3,
            c.queries as f64 / receivers,
            l.queries as f64 / receivers,
            l.expected_mse,
            l.max_abs_error,
            false_accepts
        );
    }
    println!(
        "E[MSE]: mean conditional expected linear-RGB MSE over receivers; false: served-exact terms the independent oracle disagrees with (unsafe-elimination is the negative control)."
    );
    println!("wrote {} ({} files)", a.out.display(), outputs.len());
    Ok(())
}
