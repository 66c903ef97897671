//! Writes `target/drifting-spheres.toml`: a long animation of many small spheres, the scene
//! that measures what a render holds per frame (docs/BENCHMARKS.md, "A long many-sphere
//! animation"). `spheres` spheres (default 10,000, radius 0.01-0.04) over floor36's extent
//! each drift up to 0.3 along x and y on a straight line from frame 0 to the last of `frames`
//! frames (default 400), so every frame has new geometry; an 8 x 16 receiver grid and four
//! lights keep the per-frame rendering small, so what grows with the frames shows.
//!
//! ```bash
//! cargo run --release --example drifting_spheres -- 10000 400
//! /usr/bin/time -f "%M KB %e s" target/release/aureole render --scene target/drifting-spheres.toml \
//!     --method certificate-elimination --out target/drifting --force
//! ```

use anyhow::{Context, Result, bail};
use datagen::rng::{SceneRng, Stream};
use std::fmt::Write;

fn arg(k: usize, default: usize, what: &str) -> Result<usize> {
    match std::env::args().nth(k) {
        None => Ok(default),
        Some(a) => a.parse().with_context(|| format!("{a:?} is not a {what}")),
    }
}

fn main() -> Result<()> {
    let (spheres, frames) = (arg(1, 10_000, "sphere count")?, arg(2, 400, "frame count")?);
    if !(1..=100_000).contains(&spheres) {
        bail!("{spheres} spheres is out of range (1..=100,000: the TOML stays under the scene file's 64 MiB cap)");
    }
    if !(2..=1_000).contains(&frames) {
        bail!("{frames} frames is out of range (2..=1,000, the most a schedule announces)");
    }
    let mut rng = SceneRng::new("examples/drifting-spheres", Stream::Motion);
    let mut doc = String::from(
        "# Written by `cargo run --release --example drifting_spheres` (examples/drifting_spheres.rs).\n\
         version = 1\nid = 0\n\n[receivers]\nlayout = \"grid\"\nrows = 8\ncols = 16\n\
         x = [-2.0, 2.0]\ny = [-4.0, 4.0]\nz = 0.0\nnormal = [0.0, 0.0, 1.0]\nalbedo = [0.6, 0.55, 0.5]\n",
    );
    for _ in 0..4 {
        let (x, y) = (rng.range(-2.5, 2.5), rng.range(-4.5, 4.5));
        write!(doc, "\n[[emitters]]\nposition = [{x:?}, {y:?}, 4.0]\nintensity = [1.0, 1.0, 1.0]\n")?;
    }
    for _ in 0..spheres {
        let r = rng.range(0.01, 0.04);
        let (x, y, z) = (rng.range(-2.0, 2.0), rng.range(-4.0, 4.0), rng.range(r + 0.01, 3.0));
        let (dx, dy) = (rng.range(-0.3, 0.3), rng.range(-0.3, 0.3));
        write!(
            doc,
            "\n[[spheres]]\ncenter = [{x:?}, {y:?}, {z:?}]\nradius = {r:?}\n\
             keyframes = [{{ frame = {}, center = [{:?}, {:?}, {z:?}] }}]\n",
            frames - 1,
            x + dx,
            y + dy,
        )?;
    }
    write!(doc, "\n[schedule]\nframes = {frames}\n")?;
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/drifting-spheres.toml");
    std::fs::create_dir_all(out.parent().expect("a file in target/")).context("cannot create target/")?;
    datagen::tensorfile::write_atomic(&out, doc.as_bytes(), true)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("{}: {spheres} spheres drifting over {frames} frames", out.display());
    Ok(())
}
