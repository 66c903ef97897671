//! Writes `examples/terrain.safetensors`, the points file of `examples/terrain.toml`: a wavy
//! terrain sampled as `side x side` point receivers (default 1,024 x 1,024: 1,048,576 points,
//! 75 MiB), each with the surface normal and a checkered albedo, as a renderer's G-buffer would
//! give them. Inline in the TOML these points would pass the scene file's 64 MiB cap at a
//! few hundred thousand (docs/SCENES.md, "Points files").
//!
//! ```bash
//! cargo run --release --example terrain_points -- 1024
//! cargo run --release -- render --scene examples/terrain.toml --method certificate-elimination \
//!     --frames 2 --budget 2 --out target/terrain
//! ```

use anyhow::{Context, Result, bail};
use datagen::pointsfile::{PointsData, encode};

/// Terrain height over floor36's extent (x in [-2, 2], y in [-4, 4]): below 0.15 everywhere,
/// so the scene's spheres (centres at z >= 0.6 with radii <= 0.4) clear it.
fn height(x: f64, y: f64) -> f64 {
    0.15 * (2.0 * x).sin() * (1.5 * y).cos()
}

fn main() -> Result<()> {
    let side: usize = match std::env::args().nth(1) {
        None => 1024,
        Some(a) => a.parse().with_context(|| format!("{a:?} is not a side length"))?,
    };
    if !(1..=2048).contains(&side) {
        bail!("side {side} is out of range (1..=2048: up to 4,194,304 points, the most a scene holds)");
    }
    let mut data = PointsData { positions: Vec::new(), normals: Vec::new(), albedo: Vec::new() };
    for r in 0..side {
        for c in 0..side {
            let x = -2.0 + 4.0 * (r as f64 + 0.5) / side as f64;
            let y = -4.0 + 8.0 * (c as f64 + 0.5) / side as f64;
            // The gradient of the height gives the normal (-dh/dx, -dh/dy, 1).
            let dx = 0.3 * (2.0 * x).cos() * (1.5 * y).cos();
            let dy = -0.225 * (2.0 * x).sin() * (1.5 * y).sin();
            data.positions.push([x, y, height(x, y)]);
            data.normals.push([-dx, -dy, 1.0]);
            let checker = ((x * 2.0).floor() as i64 + (y * 2.0).floor() as i64).rem_euclid(2) == 0;
            data.albedo.push(if checker { [0.8, 0.75, 0.7] } else { [0.35, 0.4, 0.3] });
        }
    }
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/terrain.safetensors");
    datagen::tensorfile::write_atomic(&out, &encode(&data), true)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("{}: {} point receivers", out.display(), data.positions.len());
    Ok(())
}
