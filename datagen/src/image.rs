//! Pictures of scenes: the exact direct-light image of the floor (every term, true
//! visibility), supersampled `scale` pixels per receiver cell, for people to look at.
//!
//! Radiance is computed in linear RGB and tone-mapped (`1 - exp(-x)`, then the sRGB curve) for
//! display only; no metric anywhere reads these pixels.

use glam::DVec3;
use rayon::prelude::*;

use crate::error::{DatagenError, Result};
use crate::oracle;
use crate::scene::{COLS, ROWS, Scene, unoccluded_at};

/// An 8-bit RGB image.
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

fn srgb(linear: f64) -> u8 {
    let x = (1.0 - (-linear * 1.6).exp()).clamp(0.0, 1.0);
    let s = if x <= 0.0031308 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Most pixels a picture may have (64 Mpx), so `scale` cannot ask for gigabytes.
pub const MAX_PIXELS: usize = 1 << 26;

/// Render `scene` (a grid of receivers: floor36's 32 x 64, or a file's) with `scale` pixels per
/// receiver cell: image rows follow x, columns follow y. With `outline`, the spheres' top-down
/// silhouettes are drawn in white. Point receivers have no floor to draw: an error.
pub fn render(scene: &Scene, scale: usize, outline: bool) -> Result<Image> {
    let Some(&g) = scene.receivers.grid() else {
        return Err(DatagenError::BadSize {
            why: format!("scene {} has point receivers, not a grid: there is no floor to draw", scene.id),
        });
    };
    let (h, w) = (g.rows * scale, g.cols * scale);
    if scale == 0 || h.checked_mul(w).is_none_or(|n| n > MAX_PIXELS) {
        return Err(DatagenError::BadSize {
            why: format!("{} x {} cells at scale {scale} is more than {MAX_PIXELS} pixels", g.rows, g.cols),
        });
    }
    let px = (g.x.1 - g.x.0) / h as f64;
    let py = (g.y.1 - g.y.0) / w as f64;
    let mut rgb = vec![0u8; h * w * 3];
    rgb.par_chunks_mut(w * 3).enumerate().for_each(|(row, line)| {
        let point = |col: usize| DVec3::new(g.x.0 + (row as f64 + 0.5) * px, g.y.0 + (col as f64 + 0.5) * py, g.z);
        // The row's shadow rays in one batch (the oracle's values, bit for bit).
        let mut batch = oracle::SegmentBatch::with_capacity(w * scene.emitters.len());
        for col in 0..w {
            for e in &scene.emitters {
                batch.push(point(col), e.position);
            }
        }
        let mut clear = batch.clearances(&scene.spheres).into_iter();
        for col in 0..w {
            let p = point(col);
            let albedo = scene.albedo[(row / scale) * g.cols + col / scale];
            let mut out = [0.0; 3];
            for e in &scene.emitters {
                if clear.next().is_some_and(oracle::visible_from_clearance) {
                    let b = unoccluded_at(p, albedo, e);
                    (0..3).for_each(|c| out[c] += b[c]);
                }
            }
            let on_rim = outline
                && scene.spheres.iter().any(|s| {
                    let d = ((p.x - s.center.x).powi(2) + (p.y - s.center.y).powi(2)).sqrt();
                    (d - s.radius).abs() < 0.75 * px.max(py)
                });
            let pix = if on_rim { [255; 3] } else { out.map(srgb) };
            line[col * 3..col * 3 + 3].copy_from_slice(&pix);
        }
    });
    Ok(Image { width: w, height: h, rgb })
}

/// An image of per-receiver linear radiance (the 32 x 64 grid), each cell `scale` pixels wide,
/// tone-mapped exactly as [`render`] does.
pub fn from_receiver_radiance(radiance: &[crate::scene::Rgb], scale: usize) -> Image {
    from_grid(radiance, ROWS, COLS, scale)
}

/// A `rows x cols` grid of values shown at most `max_side` cells a side: the mean of each
/// `k x k` block (`k` the smallest factor that fits; edge blocks average what they hold).
/// Returns the values and the shown grid's rows and columns; `k = 1` returns a copy.
pub fn block_mean(
    values: &[crate::scene::Rgb],
    rows: usize,
    cols: usize,
    max_side: usize,
) -> (Vec<crate::scene::Rgb>, usize, usize) {
    let k = rows.max(cols).div_ceil(max_side.max(1)).max(1);
    let (tr, tc) = (rows.div_ceil(k), cols.div_ceil(k));
    let mut sum = vec![[0.0f64; 3]; tr * tc];
    let mut count = vec![0u32; tr * tc];
    for (i, v) in values.iter().enumerate().take(rows * cols) {
        let t = (i / cols / k) * tc + (i % cols) / k;
        (0..3).for_each(|c| sum[t][c] += v[c]);
        count[t] += 1;
    }
    let mean = sum.iter().zip(&count).map(|(s, &n)| s.map(|x| x / n as f64)).collect();
    (mean, tr, tc)
}

/// An image of a `rows x cols` grid of linear radiance (row-major), `scale` pixels per cell.
/// Negative values (possible for unbiased estimates) clip to black: display only.
pub fn from_grid(radiance: &[crate::scene::Rgb], rows: usize, cols: usize, scale: usize) -> Image {
    assert_eq!(radiance.len(), rows * cols);
    let (h, w) = (rows * scale, cols * scale);
    let mut rgb = vec![0u8; h * w * 3];
    for row in 0..h {
        for col in 0..w {
            let px = radiance[(row / scale) * cols + col / scale].map(srgb);
            rgb[(row * w + col) * 3..(row * w + col) * 3 + 3].copy_from_slice(&px);
        }
    }
    Image { width: w, height: h, rgb }
}

/// Tile images (all the same size) into a sheet `columns` wide with a `gap`-pixel dark border.
pub fn contact_sheet(tiles: &[Image], columns: usize, gap: usize) -> Image {
    let (tw, th) = (tiles[0].width, tiles[0].height);
    let rows = tiles.len().div_ceil(columns);
    let (w, h) = (columns * (tw + gap) + gap, rows * (th + gap) + gap);
    let mut rgb = vec![24u8; w * h * 3];
    for (k, t) in tiles.iter().enumerate() {
        let (x0, y0) = (gap + (k % columns) * (tw + gap), gap + (k / columns) * (th + gap));
        for y in 0..th {
            let dst = ((y0 + y) * w + x0) * 3;
            rgb[dst..dst + tw * 3].copy_from_slice(&t.rgb[y * tw * 3..(y + 1) * tw * 3]);
        }
    }
    Image { width: w, height: h, rgb }
}

impl Image {
    /// PNG bytes of the image.
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| DatagenError::Png(e.to_string()))?;
        writer.write_image_data(&self.rgb).map_err(|e| DatagenError::Png(e.to_string()))?;
        writer.finish().map_err(|e| DatagenError::Png(e.to_string()))?;
        Ok(out)
    }
}
