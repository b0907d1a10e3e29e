//! Shi-Tomasi corners ("good features to track"): the points whose structure tensor over a
//! small block has the largest smaller eigenvalue, at least `min_distance` apart.
use glam::DVec2;

use crate::error::{Error, Result};
use crate::image::Plane;

/// Up to `max_corners` Shi-Tomasi corners of `img`, strongest first: the smaller eigenvalue of
/// the structure tensor of central-difference gradients summed over a `block × block`
/// neighbourhood, at least `quality` times the strongest response, a local maximum over its
/// 3×3 neighbours, and at least `min_distance` pixels from every stronger corner kept.
/// Corners closer than `block` to the border are not considered.
pub fn shi_tomasi(
    img: &Plane,
    max_corners: usize,
    quality: f64,
    min_distance: f64,
    block: usize,
) -> Result<Vec<DVec2>> {
    shi_tomasi_avoiding(img, max_corners, quality, min_distance, block, &[])
}

/// [`shi_tomasi`], keeping the new corners at least `min_distance` from every point of
/// `existing` too: the re-detection that keeps a point tracker at a number of live tracks
/// (new corners where tracks were lost, none on top of the tracks still alive).
pub fn shi_tomasi_avoiding(
    img: &Plane,
    max_corners: usize,
    quality: f64,
    min_distance: f64,
    block: usize,
    existing: &[DVec2],
) -> Result<Vec<DVec2>> {
    if !(quality > 0.0 && quality < 1.0 && min_distance >= 0.0 && min_distance.is_finite()) || block < 1 {
        return Err(Error::Config(format!(
            "shi_tomasi: quality {quality} must be in (0, 1), min_distance {min_distance} >= 0, block {block} >= 1"
        )));
    }
    let (w, h) = (img.width(), img.height());
    let r = block / 2 + 1;
    if w < 2 * r + 3 || h < 2 * r + 3 || max_corners == 0 {
        return Ok(Vec::new());
    }
    // Tensor entries per pixel (central differences), then box sums over the block.
    let (mut xx, mut xy, mut yy) = (vec![0.0f64; w * h], vec![0.0f64; w * h], vec![0.0f64; w * h]);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let gx = 0.5 * (img.at(x + 1, y) - img.at(x - 1, y)) as f64;
            let gy = 0.5 * (img.at(x, y + 1) - img.at(x, y - 1)) as f64;
            let k = y * w + x;
            (xx[k], xy[k], yy[k]) = (gx * gx, gx * gy, gy * gy);
        }
    }
    let half = (block / 2) as isize;
    let mut resp = vec![0.0f64; w * h];
    let mut best = 0.0f64;
    for y in r..h - r {
        for x in r..w - r {
            let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
            for dy in -half..=half {
                for dx in -half..=half {
                    let k = (y as isize + dy) as usize * w + (x as isize + dx) as usize;
                    a += xx[k];
                    b += xy[k];
                    c += yy[k];
                }
            }
            let v = 0.5 * (a + c - ((a - c) * (a - c) + 4.0 * b * b).sqrt());
            resp[y * w + x] = v;
            best = best.max(v);
        }
    }
    if best <= 0.0 {
        return Ok(Vec::new());
    }
    let thresh = quality * best;
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for y in r..h - r {
        for x in r..w - r {
            let v = resp[y * w + x];
            let is_max = v >= thresh
                && (-1isize..=1).all(|dy| {
                    (-1isize..=1).all(|dx| resp[(y as isize + dy) as usize * w + (x as isize + dx) as usize] <= v)
                });
            if is_max {
                cand.push((v, x, y));
            }
        }
    }
    // Strongest first; ties in raster order, so the result is deterministic.
    cand.sort_by(|p, q| q.0.total_cmp(&p.0).then((p.2, p.1).cmp(&(q.2, q.1))));
    // Greedy minimum distance with a bucket grid of cell size min_distance.
    let cell = min_distance.max(1.0);
    let (gw, gh) = ((w as f64 / cell).ceil() as usize + 1, (h as f64 / cell).ceil() as usize + 1);
    let mut grid: Vec<Vec<DVec2>> = vec![Vec::new(); gw * gh];
    let bucket = |p: DVec2| ((p.x / cell) as usize, (p.y / cell) as usize);
    for &p in existing.iter().filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x < w as f64 && p.y < h as f64) {
        let (cx, cy) = bucket(p);
        grid[cy * gw + cx].push(p);
    }
    let mut out = Vec::new();
    for (_, x, y) in cand {
        let p = DVec2::new(x as f64, y as f64);
        let (cx, cy) = bucket(p);
        let near = (cy.saturating_sub(1)..=(cy + 1).min(gh - 1)).any(|gy| {
            (cx.saturating_sub(1)..=(cx + 1).min(gw - 1))
                .any(|gx| grid[gy * gw + gx].iter().any(|q| q.distance(p) < min_distance))
        });
        if near {
            continue;
        }
        grid[cy * gw + cx].push(p);
        out.push(p);
        if out.len() == max_corners {
            break;
        }
    }
    Ok(out)
}
