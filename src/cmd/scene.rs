use std::path::PathBuf;

use anyhow::{Result, bail};
use datagen::image::{contact_sheet, render};
use datagen::tensorfile::write_atomic;
use datagen::{Scene, SceneRange, Split, SplitPlan};

/// Render the exact direct-light image of the floor to a PNG.
///
/// Every emitter's term with true (oracle) visibility, in linear RGB, tone-mapped for display
/// only. Pixels supersample the scene's receiver grid (floor36: 32 x 64; `--scale` pixels per
/// cell; image rows follow x, columns follow y); white rings mark the spheres' top-down
/// silhouettes. A scene file with point receivers has no floor to draw: use `--terms` or
/// `aureole render` (which writes its values as CSV). A scene file that announces motion is
/// drawn at frame 0, as written (its schedule is summarised; `aureole render` renders it). With `--split` or `--ids`, a contact
/// sheet of every scene in the range. Also prints each scene's geometry and its mean
/// visibility over all its terms (floor36: 73,728).
#[derive(clap::Args)]
pub struct Args {
    /// One scene id.
    #[arg(long, conflicts_with_all = ["split", "ids", "file"])]
    id: Option<u32>,
    /// A scene file (TOML, docs/SCENES.md) instead of a generated scene.
    #[arg(long, conflicts_with_all = ["split", "ids"])]
    file: Option<PathBuf>,
    /// Write the scene (--id or --file) as a scene file. Point receivers too many for a scene
    /// file (over 64 MiB inline) go to a points file beside it, `FILE` with the extension
    /// `.points.safetensors`, which the scene file names.
    #[arg(long, value_name = "FILE")]
    export: Option<PathBuf>,
    /// Write every (receiver, emitter) term of the scene (--id or --file) as CSV: receiver,
    /// emitter, the segment's endpoints and the oracle's signed clearance and visibility
    /// (shortest round-trip decimals), for checking another ray tracer against ours.
    #[arg(long, value_name = "FILE")]
    terms: Option<PathBuf>,
    /// A prior split (train, val, test) rendered as a contact sheet.
    #[arg(long, value_enum, conflicts_with = "ids")]
    split: Option<Split>,
    /// An inclusive id range (`a-b`) rendered as a contact sheet.
    #[arg(long)]
    ids: Option<String>,
    /// Output PNG file.
    #[arg(long, required_unless_present_any = ["export", "terms"])]
    png: Option<PathBuf>,
    /// Pixels per receiver cell (default 8 for one scene, 2 for a sheet).
    #[arg(long)]
    scale: Option<usize>,
    /// Do not draw sphere silhouettes.
    #[arg(long)]
    no_outline: bool,
    /// Replace an existing PNG or scene file.
    #[arg(long)]
    force: bool,
}

/// Every term of `scene` with the oracle's clearance, one CSV row each.
fn terms_csv(scene: &Scene) -> String {
    use std::fmt::Write;
    let clearance = scene.clearances_of(0..scene.terms());
    let mut out = String::from("receiver,emitter,px,py,pz,lx,ly,lz,clearance,visible\n");
    for (t, d) in clearance.into_iter().enumerate() {
        let (i, j) = scene.term(t);
        let (p, l) = (scene.receiver(i), scene.emitters[j].position);
        let v = datagen::oracle::visible_from_clearance(d) as u8;
        writeln!(out, "{i},{j},{},{},{},{},{},{},{d},{v}", p.x, p.y, p.z, l.x, l.y, l.z).expect("String writes");
    }
    out
}

fn describe(s: &Scene) {
    let vis = s.visibility().into_iter().filter(|&v| v).count();
    let spheres: Vec<String> = s
        .spheres
        .iter()
        .map(|sp| format!("({:.3}, {:.3}, {:.3}; r {:.3})", sp.center.x, sp.center.y, sp.center.z, sp.radius))
        .collect();
    println!(
        "scene {:>4}: mean visibility {:.4} over {} terms; spheres {}",
        s.id,
        vis as f64 / s.terms() as f64,
        s.terms(),
        spheres.join(" ")
    );
}

pub fn run(a: Args) -> Result<()> {
    if let Some(f) = &a.file {
        return finish(&a, vec![datagen::scenefile::load(f)?]);
    }
    let range: SceneRange = match (a.id, &a.split, &a.ids) {
        (Some(id), _, _) => SceneRange::new(id, id)?,
        (None, Some(s), _) => SplitPlan::default().range(*s),
        (None, None, Some(r)) => r.parse()?,
        _ => bail!("give --id N, --file FILE, --split NAME or --ids a-b"),
    };
    if range.len() > 1000 {
        bail!("{} scenes is more than a contact sheet should hold (at most 1,000)", range.len());
    }
    let files = range.ids().map(|id| datagen::scenefile::SceneFile { scene: Scene::generate(id), schedule: None });
    finish(&a, files.collect())
}

fn finish(a: &Args, files: Vec<datagen::scenefile::SceneFile>) -> Result<()> {
    if let Some(p) = &a.png
        && p.exists()
        && !a.force
    {
        bail!("{} already exists (pass --force to replace it)", p.display());
    }
    let single = files.len() == 1;
    if let Some(path) = &a.export {
        let [file] = files.as_slice() else { bail!("--export writes one scene: give --id N or --file FILE") };
        let (scene, family) = (&file.scene, if a.file.is_some() { "file" } else { "floor36" });
        let inline = datagen::scenefile::export_file(file, family);
        // Points too many for a document the loader reads go to a points file beside it,
        // written first: the document that names it is the commit marker.
        let bulk = inline.len() as u64 > datagen::scenefile::MAX_SCENE_FILE_BYTES;
        let sidecar = path.with_extension("points.safetensors");
        let name = sidecar.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let text = match bulk.then(|| datagen::scenefile::export_file_with_points(file, family, &name)).flatten() {
            Some((doc, points)) => {
                write_atomic(&sidecar, &points, a.force)?;
                println!("wrote {} ({} point receivers)", sidecar.display(), scene.receivers.len());
                doc
            }
            None => inline,
        };
        write_atomic(path, text.as_bytes(), a.force)?;
        println!(
            "wrote {} (scene {}, {} spheres, {} emitters)",
            path.display(),
            scene.id,
            scene.spheres.len(),
            scene.emitters.len()
        );
    }
    if let Some(path) = &a.terms {
        let [file] = files.as_slice() else { bail!("--terms writes one scene: give --id N or --file FILE") };
        let scene = &file.scene;
        scene.validate()?;
        write_atomic(path, terms_csv(scene).as_bytes(), a.force)?;
        println!("wrote {} ({} terms)", path.display(), scene.terms());
    }
    let scale = a.scale.unwrap_or(if single { 8 } else { 2 });
    if !(1..=64).contains(&scale) {
        bail!("--scale must be in 1..=64");
    }
    for f in &files {
        f.scene.validate()?;
        describe(&f.scene);
        if let Some(a) = &f.schedule {
            let moving = a.tracks.iter().filter(|t| !t.is_empty()).count();
            println!(
                "  announced schedule: {} frames, {moving} moving spheres, {} views (the terms and picture are frame 0's; `aureole render` renders every frame)",
                a.frames,
                a.views.len()
            );
        }
    }
    let scenes: Vec<&Scene> = files.iter().map(|f| &f.scene).collect();
    let Some(png) = &a.png else { return Ok(()) };
    let tiles = scenes.iter().map(|&s| render(s, scale, !a.no_outline)).collect::<Result<Vec<_>, _>>()?;
    let image = if single { tiles.into_iter().next().expect("one scene") } else { contact_sheet(&tiles, 6, 4) };
    write_atomic(png, &image.to_png()?, a.force)?;
    println!("wrote {} ({} x {} px)", png.display(), image.width, image.height);
    Ok(())
}
