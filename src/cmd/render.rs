use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use datagen::image::{block_mean, from_grid};
use datagen::scene::{Grid, Rgb};
use datagen::tensorfile::write_atomic;
use renderer::methods::Method;
use renderer::render::{FrameSummary, MAX_BUDGET, MAX_FRAMES, RenderConfig, SceneRender, Timing, render};

/// Render your own scene with the certified renderer and see what each method trades.
///
/// Loads a scene file (docs/SCENES.md; `aureole scene --id N --export s.toml` writes one to
/// start from) or a generated scene (--id), renders every receiver for --frames frames in a
/// row (frame 0 cold, later frames revisit the unchanged scene, where memories and certificates
/// pay off) with each chosen method at --budget physical rays per receiver, and compares each
/// estimate with the exact reference. A scene file with keyframes or a [schedule] renders its
/// announced frames instead: spheres moving along their keyframes, each frame showing its
/// viewport. Prints, per method, the batch time, queries per receiver, the expected MSE (the
/// exact conditional risk R2, or C2's path estimate above budget 2) and the largest error
/// against the reference, for the cold and the last frame.
///
/// Writes into --out: reference.{png,exr} and <method>.{png,exr} (the last frame's view;
/// PNG tone-mapped for viewing, OpenEXR with the linear values; with several budgets,
/// <method>-b<n>.{png,exr}), comparison.png (every estimate beside its error), trade.png
/// (expected MSE against physical queries, one point per method and budget), frames.csv (every method and frame; the same bytes for the same
/// scene, settings and seed), timings.csv (batch times) and render.json (settings and both
/// tables, stable keys). A scene with point receivers (no grid to draw) gets reference.csv
/// and <method>.csv (receiver, position, linear RGB) instead of the images and the sheet.
/// Existing files are refused unless --force.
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
    /// Physical rays per receiver and frame; a comma-separated list (e.g. 1,2,4,8) renders
    /// each and draws the speed/accuracy trade of every method across them (trade.png).
    #[arg(long, default_value = "2", value_parser = parse_budgets)]
    budget: BudgetList,
    /// Frames to render, the first one cold [default: a scheduled scene's announced frames,
    /// else 3 revisits of the unchanged scene]. With a schedule, at most its frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Visibility prior checkpoint (default: the one embedded in the binary).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Keys the common random numbers (the same uniforms for every method).
    #[arg(long, default_value = "aureole/render")]
    seed: String,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Pixels per receiver cell in the PNGs (lowered for a large grid so a PNG is at most
    /// 4,096 pixels a side).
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

/// The parsed `--budget` value: distinct budgets in the order given.
#[derive(Clone, Debug)]
pub struct BudgetList(Vec<usize>);

fn parse_budgets(s: &str) -> Result<BudgetList, String> {
    let mut out = Vec::new();
    for b in s.split(',').map(str::trim) {
        let n: usize = b.parse().map_err(|_| format!("budget {b:?} is not a whole number"))?;
        if !(1..=MAX_BUDGET).contains(&n) {
            return Err(format!("budget {n} is out of range (1..={MAX_BUDGET})"));
        }
        if out.contains(&n) {
            return Err(format!("budget {n} is listed twice"));
        }
        out.push(n);
    }
    if out.len() > 16 {
        return Err(format!("{} budgets; at most 16 per render", out.len()));
    }
    Ok(BudgetList(out))
}

/// What was rendered, saved beside the tables.
#[derive(serde::Serialize)]
struct Settings<'a> {
    scene_id: u32,
    scene_file: Option<&'a Path>,
    budgets: &'a [usize],
    frames: usize,
    /// Whether the scene file announces motion or views.
    scheduled: bool,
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
fn exr_bytes(radiance: &[Rgb], (rows, cols): (usize, usize)) -> Result<Vec<u8>> {
    use exr::prelude::*;
    anyhow::ensure!(radiance.len() == rows * cols, "{} receivers for a {rows} x {cols} image", radiance.len());
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let v = radiance[y * cols + x];
        (v[0] as f32, v[1] as f32, v[2] as f32)
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_channels((cols, rows), channels).write().to_buffered(&mut bytes).context("encoding OpenEXR")?;
    Ok(bytes.into_inner())
}

/// Point receivers' linear radiance, one CSV row each (`receiver,x,y,z,r,g,b`): what the
/// images are for a grid.
fn points_csv(radiance: &[Rgb], ids: &[usize], scene: &datagen::Scene) -> String {
    use std::fmt::Write;
    let mut out = String::from("receiver,x,y,z,r,g,b\n");
    for (&i, v) in ids.iter().zip(radiance) {
        let p = scene.receiver(i);
        writeln!(out, "{i},{},{},{},{},{},{}", p.x, p.y, p.z, v[0], v[1], v[2]).expect("String writes");
    }
    out
}

/// Longest side, in cells, of a comparison-sheet tile: larger grids are shown as block means
/// (the full-size images are written beside it).
const SHEET_TILE_CELLS: usize = 256;
/// Longest side, in pixels, of a full-size PNG: `--scale` is lowered for a large grid.
const MAX_IMAGE_SIDE: usize = 4096;

/// The PNG and OpenEXR images of a grid render (the last frame's window, `rows x cols`) and
/// its comparison sheet per budget.
fn write_grid_images(
    a: &Args,
    scene: &datagen::Scene,
    (rows, cols): (usize, usize),
    frames: usize,
    budgets: &[usize],
    renders: &[(usize, SceneRender)],
) -> Result<()> {
    let reference = &renders[0].1.reference;
    let g = (rows, cols);
    let scale = a.scale.min((MAX_IMAGE_SIDE / rows.max(cols)).max(1));
    let png = |r: &[Rgb]| from_grid(r, rows, cols, scale).to_png();
    write_atomic(&a.out.join("reference.png"), &png(reference)?, true)?;
    write_atomic(&a.out.join("reference.exr"), &exr_bytes(reference, g)?, true)?;
    // Sheet tiles: block means of at most SHEET_TILE_CELLS a side, `small` pixels per cell.
    let tile = |r: &[Rgb]| {
        let (m, tr, tc) = block_mean(r, rows, cols, SHEET_TILE_CELLS);
        let small = (a.scale / 2 + 1).min((1024 / tr.max(tc)).max(1));
        from_grid(&m, tr, tc, small)
    };
    for (b, out) in renders {
        let sfx = budget_suffix(budgets, *b);
        let mut tiles = vec![tile(reference), tile(&vec![[0.0; 3]; reference.len()])];
        let mut labels = vec!["exact reference".to_string()];
        for mr in &out.methods {
            let stem = format!("{}{sfx}", file_stem(mr.method));
            write_atomic(&a.out.join(format!("{stem}.png")), &png(&mr.estimate)?, true)?;
            write_atomic(&a.out.join(format!("{stem}.exr")), &exr_bytes(&mr.estimate, g)?, true)?;
            let error: Vec<Rgb> = mr
                .estimate
                .iter()
                .zip(reference)
                .map(|(y, r)| std::array::from_fn(|c| 4.0 * (y[c] - r[c]).abs()))
                .collect();
            tiles.push(tile(&mr.estimate));
            tiles.push(tile(&error));
            labels.push(file_stem(mr.method));
        }
        crate::figures::labelled_sheet(
            &a.out.join(format!("comparison{sfx}.png")),
            &format!("scene {}: last frame ({frames} of {frames}), budget {b}", scene.id),
            &["estimate".to_string(), "|error| x 4".to_string()],
            &labels,
            &tiles,
        )?;
    }
    Ok(())
}

fn file_stem(m: Method) -> String {
    m.name().replace('_', "-")
}

/// The file-name suffix of one budget's images: none when a single budget is rendered.
fn budget_suffix(budgets: &[usize], b: usize) -> String {
    if budgets.len() == 1 { String::new() } else { format!("-b{b}") }
}

/// Expected MSE floor of the trade figure's log axis (a fully certified frame has exactly 0).
const MSE_FLOOR: f64 = 1e-12;

pub fn run(a: Args) -> Result<()> {
    if !(1..=64).contains(&a.scale) {
        bail!("--scale must be in 1..=64");
    }
    let budgets = a.budget.0.clone();
    let datagen::scenefile::SceneFile { scene, schedule } = match (&a.scene, a.id) {
        (Some(f), _) => datagen::scenefile::load(f)?,
        (None, Some(id)) => datagen::scenefile::SceneFile { scene: datagen::Scene::generate(id), schedule: None },
        (None, None) => bail!("give --scene FILE or --id N"),
    };
    let frames = match (a.frames, &schedule) {
        (Some(n), Some(s)) if n > s.frames => {
            bail!("--frames {n}: the scene's schedule announces {} frames (render at most those)", s.frames)
        }
        (Some(n), _) => n,
        (None, Some(s)) => s.frames,
        (None, None) => 3,
    };
    if !(1..=MAX_FRAMES).contains(&frames) {
        bail!("--frames must be in 1..={MAX_FRAMES}");
    }
    let methods = a.method.0.clone();
    // A grid (or a grid window) gets images (PNG to look at, OpenEXR with the linear values)
    // and a comparison sheet; point receivers get a CSV of their values instead.
    let grid = match &schedule {
        Some(s) => s.shown(&scene.receivers, frames - 1).shape,
        None => scene.receivers.grid().map(|g: &Grid| (g.rows, g.cols)),
    };
    let image_exts: &[&str] = if grid.is_some() { &["png", "exr"] } else { &["csv"] };
    // Every output path, checked before anything is written: a refused run writes nothing.
    let mut outputs: Vec<PathBuf> = ["trade.png", "frames.csv", "timings.csv", "render.json"]
        .iter()
        .map(|f| a.out.join(f))
        .chain(image_exts.iter().map(|e| a.out.join(format!("reference.{e}"))))
        .collect();
    for &b in &budgets {
        let sfx = budget_suffix(&budgets, b);
        if grid.is_some() {
            outputs.push(a.out.join(format!("comparison{sfx}.png")));
        }
        for &m in &methods {
            for e in image_exts {
                outputs.push(a.out.join(format!("{}{sfx}.{e}", file_stem(m))));
            }
        }
    }
    if !a.force
        && let Some(p) = outputs.iter().find(|p| std::fs::symlink_metadata(p).is_ok())
    {
        bail!("{} already exists (pass --force to replace the render's files)", p.display());
    }

    let prior = super::checkpoint(a.checkpoint.as_deref())?;
    let p_const = prior.train_mean_visibility()?;
    let counterfactual = methods
        .iter()
        .any(|m| m.spec().counterfactual_control())
        .then(crate::embedded::counterfactual)
        .transpose()?
        .map(Arc::new);
    let pb = super::progress((budgets.len() * methods.len() * frames) as u64, "render");
    let schedule = schedule.map(Arc::new);
    let mut renders: Vec<(usize, SceneRender)> = Vec::with_capacity(budgets.len());
    for &b in &budgets {
        let cfg = RenderConfig {
            methods: methods.clone(),
            budget: b,
            frames,
            sampling_seed: a.seed.clone(),
            counterfactual: counterfactual.clone(),
            schedule: schedule.clone(),
        };
        renders.push((b, render(&scene, &cfg, &prior, p_const, || pb.inc(1))?));
    }
    pb.finish_and_clear();
    let reference = &renders[0].1.reference;
    let shown = &renders[0].1.shown;

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    match grid {
        Some(g) => write_grid_images(&a, &scene, g, frames, &budgets, &renders)?,
        None => {
            write_atomic(&a.out.join("reference.csv"), points_csv(reference, &shown.ids, &scene).as_bytes(), true)?;
            for (b, out) in &renders {
                for mr in &out.methods {
                    let path = a.out.join(format!("{}{}.csv", file_stem(mr.method), budget_suffix(&budgets, *b)));
                    write_atomic(&path, points_csv(&mr.estimate, &shown.ids, &scene).as_bytes(), true)?;
                }
            }
        }
    }
    let rows: Vec<FrameSummary> =
        renders.iter().flat_map(|(_, r)| r.methods.iter().flat_map(|m| m.frames.iter().cloned())).collect();
    super::write_csv(&a.out.join("frames.csv"), &rows)?;
    let timings: Vec<Timing> =
        renders.iter().flat_map(|(_, r)| r.methods.iter().flat_map(|m| m.timings.iter().cloned())).collect();
    super::write_csv(&a.out.join("timings.csv"), &timings)?;
    let prior_seconds = renders.iter().map(|(_, r)| r.prior_seconds).sum();
    let json = RenderJson {
        settings: Settings {
            scene_id: scene.id,
            scene_file: a.scene.as_deref(),
            budgets: &budgets,
            frames,
            scheduled: schedule.is_some(),
            seed: &a.seed,
            receivers: scene.receivers.len(),
            emitters: scene.emitters.len(),
            spheres: scene.spheres.len(),
            prior_seconds,
        },
        frames: &rows,
        timings: &timings,
    };
    write_atomic(&a.out.join("render.json"), &serde_json::to_vec_pretty(&json)?, true)?;

    // The trade: per method, one point per budget (mean physical queries per receiver and mean
    // expected MSE over the frames), joined in budget order. Queries, not seconds, on the x axis:
    // they are deterministic, and batch times per budget differ by less than this machine's
    // run-to-run noise (the tables and timings.csv have the times).
    let mut ordered = budgets.clone();
    ordered.sort_unstable();
    let trade: Vec<(String, Vec<(f64, f64)>)> = methods
        .iter()
        .map(|&m| {
            let points = ordered
                .iter()
                .map(|&b| {
                    let f: Vec<&FrameSummary> = rows.iter().filter(|r| r.method == m && r.budget == b).collect();
                    let n = f.len() as f64;
                    let queries = f.iter().map(|r| r.queries as f64 / r.receivers as f64).sum::<f64>() / n;
                    let mse = f.iter().map(|r| r.expected_mse).sum::<f64>() / n;
                    (queries, mse.max(MSE_FLOOR).log10())
                })
                .collect();
            (file_stem(m), points)
        })
        .collect();
    let series: Vec<crate::figures::Series> = trade
        .iter()
        .enumerate()
        .map(|(k, (name, points))| crate::figures::Series {
            name,
            points: points.clone(),
            color: crate::figures::colour(k),
        })
        .collect();
    crate::figures::line_chart(
        &a.out.join("trade.png"),
        &format!("scene {}: accuracy vs physical queries, budgets {:?}, {frames} frames", scene.id, ordered),
        "mean physical queries per receiver and frame",
        &format!("log10 mean expected MSE (floor {MSE_FLOOR:e})"),
        &series,
        None,
        true,
    )?;

    println!(
        "scene {}: {} receivers x {} emitters, {} spheres{}; prior evaluated in {:.1} ms",
        scene.id,
        scene.receivers.len(),
        scene.emitters.len(),
        scene.spheres.len(),
        match &schedule {
            Some(s) if s.moves() => format!(", announced motion over {frames} frames"),
            Some(_) => format!(", announced views over {frames} frames"),
            None => String::new(),
        },
        prior_seconds * 1e3
    );
    let last = frames - 1;
    for (b, out) in &renders {
        println!("budget {b} rays per receiver:");
        println!(
            "  {:<36} {:>9} {:>9} {:>8} {:>8} {:>11} {:>11} {:>6}",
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
                "  {:<36} {:>9.2} {:>9.2} {:>8.3} {:>8.3} {:>11.3e} {:>11.3e} {:>6}",
                file_stem(mr.method),
                tc.batch_us / 1e3,
                tl.batch_us / 1e3,
                c.queries as f64 / c.receivers as f64,
                l.queries as f64 / l.receivers as f64,
                l.expected_mse,
                l.max_abs_error,
                false_accepts
            );
        }
    }
    println!(
        "E[MSE]: mean conditional expected linear-RGB MSE over receivers; false: served-exact terms the independent oracle disagrees with (unsafe-elimination is the negative control)."
    );
    println!("wrote {} ({} files)", a.out.display(), outputs.len());
    Ok(())
}
