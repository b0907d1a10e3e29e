//! Nearest-bin joint statistics of the SCV family (spec `appearance-models.md` §3.3, §4.2-4.4;
//! thesis Eq. 5.8-5.13): the bins of a patch and the intensity maps of SCV, RSCV and LSCV.
//!
//! ```text
//! bin(v)  = ⌊v + 1/2⌋ clamped to 0..L        (ψ_nearest(s) = 1 for −1/2 < s ≤ 1/2, v in bin units)
//! h(j)    = Σ_{k : bin(c_k) = j} a_k / #{k : bin(c_k) = j}     (j when no pixel has bin j)
//! ```
//! `h(j) = E[a | bin(c) = j]` is the conditional mean of the thesis's joint histogram with `a`
//! kept as a value instead of rounded to its bin (the spec's `Σ_i i H(i, j) / Σ_i H(i, j)` with
//! `H(i, j) = #{k : bin(a_k) = i, bin(c_k) = j}` rounds it): the map is then continuous in `a`,
//! so a search method's residual does not jump as the moving patch's pixels cross bins, and
//! the iterations meet their ε (measured: docs/RESULTS.md). One pass over the pixels and one
//! over the bins, `O(P + L)`, instead of clearing and scanning the `L × L` histogram. SCV takes
//! `a = I_t`, `c = I_0` (the map of the template into the current patch's intensities); RSCV
//! the reverse. On the arena's lanes, [`conditional_map`] maps a whole patch (SCV, RSCV) and
//! [`local_affine_map`] blends LSCV's per-window affine fits (thesis §5.1.4).

/// The nearest bin of `v` (in bin units) among `bins`, `⌊v + 1/2⌋` clamped to `0..bins`
/// (non-finite values go to bin 0).
pub fn nearest_bin(v: f32, bins: usize) -> u16 {
    let b = (v + 0.5).floor();
    if b.is_nan() || b <= 0.0 {
        0
    } else {
        (b as usize).min(bins - 1) as u16
    }
}

/// The largest bin count the lane kernels take (their histograms live on the stack).
pub const MAX_BINS: usize = 256;

/// Pixels per chunk of the lane kernels (their bins live on the stack too).
const CHUNK: usize = 256;

/// The nearest bins of `scale · v` (the [`nearest_bin`] rule, written so that it vectorises:
/// clamping before the truncation makes it a floor and sends NaN to bin 0). Bins are `u8`
/// (`MAX_BINS` is 256), so indexing a `MAX_BINS` table with one needs no bounds check.
#[inline(always)]
fn bins_of(out: &mut [u8], v: &[f32], scale: f32, top: f32) {
    debug_assert!(top < MAX_BINS as f32);
    for (o, &x) in out.iter_mut().zip(v) {
        let b = (x * scale + 0.5).max(0.0).min(top);
        // SAFETY: `b` is finite and in `0..=top` (`max` drops NaN, `top` < 256), so it fits.
        *o = unsafe { b.to_int_unchecked::<i32>() } as u8;
    }
}

/// `Σ s a` and the count per bin of `s c`, over the pixels of the lanes whose `valid` is
/// positive, added to `sums` and `counts`.
fn accumulate(
    sums: &mut [f32; MAX_BINS],
    counts: &mut [u32; MAX_BINS],
    a: &[f32],
    c: &[f32],
    valid: &[f32],
    scale: f32,
    top: f32,
) {
    let mut bc = [0u8; CHUNK];
    for ((a, c), valid) in a.chunks(CHUNK).zip(c.chunks(CHUNK)).zip(valid.chunks(CHUNK)) {
        let m = a.len();
        bins_of(&mut bc[..m], c, scale, top);
        for ((&x, &j), &v) in a.iter().zip(&bc[..m]).zip(valid) {
            let inside = v > 0.0;
            // (A masked pixel's value may be anything, NaN padding included: select, not multiply.)
            sums[j as usize] += if inside { x * scale } else { 0.0 };
            counts[j as usize] += u32::from(inside);
        }
    }
}

/// The conditional means `h(j)` (bin units) of [`accumulate`]'s sums; an empty bin maps to
/// itself.
#[inline(always)]
fn means(sums: &[f32; MAX_BINS], counts: &[u32; MAX_BINS], j: usize) -> f64 {
    if counts[j] == 0 {
        j as f64
    } else {
        sums[j] as f64 / counts[j] as f64
    }
}

/// Replaces the entries of the empty bins of `h` by the linear interpolation between the
/// nearest non-empty ones (the nearest one's value beyond the first or the last); all empty
/// leaves `h` alone.
fn fill_empty(h: &mut [f32], counts: &[u32]) {
    let mut last: Option<usize> = None;
    for j in 0..h.len() {
        if counts[j] == 0 {
            continue;
        }
        match last {
            None => (0..j).for_each(|i| h[i] = h[j]),
            Some(l) => {
                for i in l + 1..j {
                    h[i] = h[l] + (h[j] - h[l]) * (i - l) as f32 / (j - l) as f32;
                }
            }
        }
        last = Some(j);
    }
    if let Some(l) = last {
        for i in l + 1..h.len() {
            h[i] = h[l];
        }
    }
}

fn check_bins(bins: usize, scale: f32) {
    assert!((2..=MAX_BINS).contains(&bins), "histogram: {bins} bins (2..={MAX_BINS})");
    assert!(scale.is_finite() && scale > 0.0, "histogram: scale {scale}");
}

/// SCV's mapped template and RSCV's mapped current patch on lanes (spec §4.2, §4.3): with
/// values in bin units `s · v` (`s = scale`, `(L − 1)/255` for 8-bit pixels),
/// `out_k = h(bin(s c_k)) / s`, `h(j) = E[s a | bin(s c) = j]` over the pixels whose
/// `valid` is positive (an empty bin maps to itself), for every `k` (masked pixels too: the
/// caller's residual masks them). With `interpolate`, the lookup is linear between the bins
/// around `s c_k` instead (MTF's `weighted_mapping`: continuous in `c`, which RSCV needs to
/// converge, its map applying to the moving patch), and an empty bin takes the value linear
/// between its nearest non-empty neighbours (the nearest one's beyond the last), so that a
/// pixel next to an empty bin is not pulled towards the identity. SCV takes `a = I_t`, `c = I_0`; RSCV
/// `a = I_0`, `c = I_t`. `O(P + L)`, no allocation. Returns the number of valid pixels.
///
/// # Panics
/// If the lanes differ in length, `bins` is outside `2..=MAX_BINS` or `scale` is not positive.
pub fn conditional_map(
    out: &mut [f32],
    a: &[f32],
    c: &[f32],
    valid: &[f32],
    bins: usize,
    scale: f32,
    interpolate: bool,
) -> usize {
    check_bins(bins, scale);
    let n = out.len();
    assert!(a.len() == n && c.len() == n && valid.len() == n, "conditional_map: lane lengths");
    let top = (bins - 1) as f32;
    let (mut sums, mut counts) = ([0f32; MAX_BINS], [0u32; MAX_BINS]);
    accumulate(&mut sums, &mut counts, a, c, valid, scale, top);
    let mut h = [0f32; MAX_BINS];
    for (j, hj) in h.iter_mut().enumerate().take(bins) {
        *hj = (means(&sums, &counts, j) / scale as f64) as f32;
    }
    if interpolate {
        fill_empty(&mut h[..bins], &counts[..bins]);
        // h(j0) + t (h(j0 + 1) − h(j0)), j0 = ⌊s c⌋ in 0..L−1, t clamped to [0, 1].
        let mut dh = [0f32; MAX_BINS];
        for j in 0..bins - 1 {
            dh[j] = h[j + 1] - h[j];
        }
        for (o, &v) in out.iter_mut().zip(c) {
            let x = (v * scale).max(0.0).min(top);
            let j0 = (x as usize).min(bins - 2);
            *o = h[j0] + (x - j0 as f32) * dh[j0];
        }
    } else {
        let mut bc = [0u8; CHUNK];
        for (out, c) in out.chunks_mut(CHUNK).zip(c.chunks(CHUNK)) {
            bins_of(&mut bc[..c.len()], c, scale, top);
            for (o, &b) in out.iter_mut().zip(&bc) {
                *o = h[b as usize];
            }
        }
    }
    counts[..bins].iter().map(|&c| c as usize).sum()
}

/// The sub-regions of LSCV (spec §4.4): `ku × kv` overlapping windows of the sampling grid,
/// `spacing` points apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Regions {
    /// Windows along x.
    pub ku: usize,
    /// Windows along y.
    pub kv: usize,
    /// Grid points from one window's start to the next's.
    pub spacing: usize,
}

impl Regions {
    /// The windows' size on a `res_x × res_y` grid, `(res − (k − 1) · spacing)` per axis, or
    /// `None` when a window would be empty.
    pub fn size(&self, res_x: usize, res_y: usize) -> Option<(usize, usize)> {
        let side =
            |res: usize, k: usize| res.checked_sub((k.checked_sub(1)?).checked_mul(self.spacing)?).filter(|&s| s > 0);
        Some((side(res_x, self.ku)?, side(res_y, self.kv)?))
    }
}

/// LSCV's blending weights (spec §4.4): `W_rk = w_rk / Σ_r' w_r'k`,
/// `w_rk = 1/(1 + |x_k − centre_r|²)` for the windows `r` (row-major over `kv × ku`) and the
/// points `k` of a `res_x × res_y` grid, as `ku · kv` planes of `res_x · res_y` values. They
/// depend on the grid only: computed once, read by [`local_affine_map`] every remap.
///
/// # Panics
/// On an empty window.
pub fn local_weights(res_x: usize, res_y: usize, regions: Regions) -> Vec<f32> {
    let (wx, wy) = regions.size(res_x, res_y).expect("local_weights: empty windows");
    let (n, r) = (res_x * res_y, regions.ku * regions.kv);
    let centre = |k: usize, w: usize| (k * regions.spacing) as f64 + (w - 1) as f64 / 2.0;
    let mut out = vec![0f32; r * n];
    for k in 0..n {
        let (x, y) = ((k % res_x) as f64, (k / res_x) as f64);
        let w: Vec<f64> = (0..r)
            .map(|i| 1.0 / (1.0 + (x - centre(i % regions.ku, wx)).powi(2) + (y - centre(i / regions.ku, wy)).powi(2)))
            .collect();
        let total: f64 = w.iter().sum();
        for (i, wi) in w.iter().enumerate() {
            out[i * n + k] = (wi / total) as f32;
        }
    }
    out
}

/// LSCV's mapped template on lanes (spec §4.4; thesis §5.1.4 with the erratum to Eq. 5.12):
/// per window `r`, the map `h_r` of [`conditional_map`] over the window's pixels (all
/// channels), its least-squares affine fit `h_r(j) ≈ a_r j + b_r` over all bins `j` (empty
/// bins included, as themselves), then `out_k = Σ_r W_rk (a_r c_k + b_r / s)` with the
/// [`local_weights`] `weights`. The lanes hold `channels` planes of `n_pad` values, the first
/// `res_x · res_y` of each the grid in row-major order (the rest is left alone); `a` is
/// `I_t`, `c` is `I_0`. `O(K (P_r + L) + K P)` for `K` windows of `P_r` pixels; no allocation.
///
/// # Panics
/// On lanes shorter than the grid, weights of another grid, an empty window, more than 64
/// windows, or the [`conditional_map`] conditions.
#[allow(clippy::too_many_arguments)]
pub fn local_affine_map(
    out: &mut [f32],
    a: &[f32],
    c: &[f32],
    valid: &[f32],
    (res_x, res_y, n_pad, channels): (usize, usize, usize, usize),
    regions: Regions,
    weights: &[f32],
    bins: usize,
    scale: f32,
) {
    check_bins(bins, scale);
    let (wx, wy) = regions.size(res_x, res_y).expect("local_affine_map: empty windows");
    let (n, r) = (res_x * res_y, regions.ku * regions.kv);
    assert!(n <= n_pad && [out.len(), a.len(), c.len(), valid.len()].iter().all(|&l| l >= channels * n_pad));
    assert!(r <= 64 && weights.len() == r * n, "local_affine_map: {r} windows, {} weights", weights.len());
    let top = (bins - 1) as f32;
    // The fit's design [j, 1] over j = 0..L: a = Σ (j − j̄)(h_j − h̄) / Σ (j − j̄)², b = h̄ − a j̄.
    let jbar = (bins - 1) as f64 / 2.0;
    let sxx: f64 = (0..bins).map(|j| (j as f64 - jbar).powi(2)).sum();
    let mut fit = [(0f32, 0f32); 64];
    for (i, fit) in fit.iter_mut().enumerate().take(r) {
        let (x0, y0) = ((i % regions.ku) * regions.spacing, (i / regions.ku) * regions.spacing);
        let (mut sums, mut counts) = ([0f32; MAX_BINS], [0u32; MAX_BINS]);
        for ch in 0..channels {
            for y in y0..y0 + wy {
                let row = ch * n_pad + y * res_x + x0..ch * n_pad + y * res_x + x0 + wx;
                accumulate(&mut sums, &mut counts, &a[row.clone()], &c[row.clone()], &valid[row], scale, top);
            }
        }
        let hbar = (0..bins).map(|j| means(&sums, &counts, j)).sum::<f64>() / bins as f64;
        let sxy: f64 = (0..bins).map(|j| (j as f64 - jbar) * (means(&sums, &counts, j) - hbar)).sum();
        let slope = sxy / sxx;
        *fit = (slope as f32, ((hbar - slope * jbar) / scale as f64) as f32);
    }
    for ch in 0..channels {
        let (out, c) = (&mut out[ch * n_pad..ch * n_pad + n], &c[ch * n_pad..ch * n_pad + n]);
        for (i, &(g, b)) in fit.iter().enumerate().take(r) {
            let w = &weights[i * n..(i + 1) * n];
            if i == 0 {
                out.iter_mut().zip(c.iter().zip(w)).for_each(|(o, (c, w))| *o = w * (g * c + b));
            } else {
                out.iter_mut().zip(c.iter().zip(w)).for_each(|(o, (c, w))| *o += w * (g * c + b));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn nearest_bins_follow_the_half_open_rule() {
        for (v, b) in [(0.0, 0), (0.49, 0), (0.5, 1), (1.5, 2), (2.4999, 2), (62.6, 63), (63.4, 63), (70.0, 63)] {
            assert_eq!(nearest_bin(v, 64), b, "{v}");
        }
        assert_eq!((nearest_bin(-3.0, 64), nearest_bin(f32::NAN, 64)), (0, 0));
    }

    /// The lanes' map against the definition (the mean of `s a` over the pixels of each bin of
    /// `s c`, in f64), with masked pixels, NaN padding and values off both ends of the range.
    #[test]
    fn the_lane_map_follows_the_definition() {
        let mut rng = rng(11);
        for (n, l) in [(1, 2), (17, 8), (255, 64), (256, 64), (2500, 64), (7500, 256), (1001, 16)] {
            let scale = (l - 1) as f32 / 255.0;
            let a = uniform_vec(&mut rng, n, -10.0, 265.0);
            let mut c = uniform_vec(&mut rng, n, 0.0, 255.0);
            let valid: Vec<f32> = (0..n).map(|k| if k % 7 == 3 { 0.0 } else { 1.0 }).collect();
            if n > 2 {
                c[n - 1] = f32::NAN;
            }
            let bin = |v: &f32| nearest_bin(v * scale, l);
            let keep: Vec<usize> = (0..n).filter(|&k| valid[k] > 0.0).collect();
            let (mut sums, mut counts) = (vec![0.0f64; l], vec![0u32; l]);
            for &k in &keep {
                sums[bin(&c[k]) as usize] += (a[k] * scale) as f64;
                counts[bin(&c[k]) as usize] += 1;
            }
            let h: Vec<f32> =
                (0..l).map(|j| if counts[j] > 0 { (sums[j] / counts[j] as f64) as f32 } else { j as f32 }).collect();
            let mut out = vec![f32::NAN; n];
            let w = conditional_map(&mut out, &a, &c, &valid, l, scale, false);
            assert_eq!(w, keep.len());
            let want: Vec<f32> = c.iter().map(|v| h[bin(v) as usize] / scale).collect();
            assert_close_slices(&out, &want, 1e-5, &format!("n {n} L {l}"));
            // Interpolated: linear between the bins around s c (the ends held flat), the empty
            // bins filled from their neighbours.
            conditional_map(&mut out, &a, &c, &valid, l, scale, true);
            let mut h = h.clone();
            let filled: Vec<f32> = (0..l)
                .map(|j| {
                    if counts[j] > 0 {
                        return h[j];
                    }
                    let below = (0..j).rev().find(|&i| counts[i] > 0);
                    let above = (j + 1..l).find(|&i| counts[i] > 0);
                    match (below, above) {
                        (Some(b), Some(a)) => h[b] + (h[a] - h[b]) * (j - b) as f32 / (a - b) as f32,
                        (Some(b), None) => h[b],
                        (None, Some(a)) => h[a],
                        (None, None) => h[j],
                    }
                })
                .collect();
            h.copy_from_slice(&filled);
            let want: Vec<f32> = c
                .iter()
                .map(|v| {
                    let x = (v * scale).clamp(0.0, (l - 1) as f32);
                    let x = if x.is_nan() { 0.0 } else { x };
                    let j0 = (x.floor() as usize).min(l.saturating_sub(2));
                    let j1 = (j0 + 1).min(l - 1);
                    (h[j0] + (x - j0 as f32) * (h[j1] - h[j0])) / scale
                })
                .collect();
            assert_close_slices(&out, &want, 1e-4, &format!("interpolated, n {n} L {l}"));
        }
    }

    /// LSCV's map against a direct f64 evaluation of spec §4.4 (the affine fit by its normal
    /// equations), on a 50 × 50 grid with 3 channels and on a small odd grid.
    #[test]
    fn the_local_map_follows_the_definition() {
        let mut rng = rng(12);
        for (rx, ry, ch, regions, l) in [
            (50usize, 50usize, 1, Regions { ku: 3, kv: 3, spacing: 10 }, 64),
            (13, 9, 3, Regions { ku: 2, kv: 3, spacing: 3 }, 16),
            (5, 5, 1, Regions { ku: 1, kv: 1, spacing: 10 }, 8),
        ] {
            let np = (rx * ry).div_ceil(16) * 16;
            let scale = (l - 1) as f32 / 255.0;
            let c = uniform_vec(&mut rng, ch * np, 0.0, 255.0);
            // The current patch: a smooth non-linear map of the template plus noise.
            let a: Vec<f32> = c.iter().map(|v| 255.0 * (v / 255.0).powf(1.7) + uniform(&mut rng, -4.0, 4.0)).collect();
            let valid: Vec<f32> =
                (0..ch * np).map(|k| if k % np < rx * ry && k % 11 != 5 { 1.0 } else { 0.0 }).collect();
            let mut out = vec![f32::NAN; ch * np];
            let weights = local_weights(rx, ry, regions);
            local_affine_map(&mut out, &a, &c, &valid, (rx, ry, np, ch), regions, &weights, l, scale);
            let (wx, wy) = regions.size(rx, ry).unwrap();
            let bin = |v: f32| nearest_bin(v * scale, l) as f64;
            let mut fits = vec![];
            for v in 0..regions.kv {
                for u in 0..regions.ku {
                    let (mut s, mut n) = (vec![0.0f64; l], vec![0.0f64; l]);
                    for k in 0..ch * np {
                        let (x, y) = ((k % np) % rx, (k % np) / rx);
                        let inside = x >= u * regions.spacing && x < u * regions.spacing + wx;
                        if valid[k] > 0.0 && inside && y >= v * regions.spacing && y < v * regions.spacing + wy {
                            s[bin(c[k]) as usize] += (a[k] * scale) as f64;
                            n[bin(c[k]) as usize] += 1.0;
                        }
                    }
                    let h: Vec<f64> = (0..l).map(|j| if n[j] > 0.0 { s[j] / n[j] } else { j as f64 }).collect();
                    // Normal equations of min Σ_j (h_j − α j − β)².
                    let (sj, sjj, sh, sjh) = (0..l).fold((0.0, 0.0, 0.0, 0.0), |(a, b, c, d), j| {
                        let jf = j as f64;
                        (a + jf, b + jf * jf, c + h[j], d + jf * h[j])
                    });
                    let det = l as f64 * sjj - sj * sj;
                    let alpha = (l as f64 * sjh - sj * sh) / det;
                    let beta = (sjj * sh - sj * sjh) / det;
                    let centre = (
                        (u * regions.spacing) as f64 + (wx - 1) as f64 / 2.0,
                        (v * regions.spacing) as f64 + (wy - 1) as f64 / 2.0,
                    );
                    fits.push((alpha, beta, centre));
                }
            }
            for k in 0..ch * np {
                let (x, y) = ((k % np) % rx, (k % np) / rx);
                if k % np >= rx * ry {
                    assert!(out[k].is_nan(), "padding is left alone");
                    continue;
                }
                let ws: Vec<f64> = fits
                    .iter()
                    .map(|(_, _, (cx, cy))| 1.0 / (1.0 + (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)))
                    .collect();
                let wsum: f64 = ws.iter().sum();
                let want: f64 = fits
                    .iter()
                    .zip(&ws)
                    .map(|((al, be, _), w)| w / wsum * (al * c[k] as f64 + be / scale as f64))
                    .sum();
                assert!(
                    (out[k] as f64 - want).abs() < 1e-4 * (1.0 + want.abs()),
                    "{rx}x{ry}x{ch} k {k}: {} against {want}",
                    out[k]
                );
            }
        }
    }

    #[test]
    fn window_sizes_refuse_empty_windows() {
        let r = Regions { ku: 3, kv: 3, spacing: 10 };
        assert_eq!(r.size(50, 50), Some((30, 30)));
        assert_eq!(r.size(20, 50), None);
        assert_eq!(r.size(21, 21), Some((1, 1)));
        assert_eq!(Regions { ku: 0, kv: 1, spacing: 1 }.size(5, 5), None);
    }
}
