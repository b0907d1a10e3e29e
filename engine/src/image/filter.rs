//! Separable Gaussian smoothing with an explicit border policy (thesis §8.3: 5×5 kernel,
//! σ = 3, as MTF's `gauss_kernel_size 5, gauss_sigma 3`).
use super::Plane;

/// How pixels outside the image are read by filters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BorderPolicy {
    /// `I[-1] = I[0]`: repeat the edge pixel.
    Replicate,
    /// `I[-1] = I[1]`: mirror about the edge pixel (OpenCV's default, `BORDER_REFLECT_101`).
    #[default]
    Reflect101,
}

impl BorderPolicy {
    /// Maps a possibly out-of-range index to `0..n` (`n >= 2`).
    pub fn index(self, i: isize, n: usize) -> usize {
        let n = n as isize;
        let mut i = i;
        match self {
            BorderPolicy::Replicate => i.clamp(0, n - 1) as usize,
            BorderPolicy::Reflect101 => {
                // Repeated reflection handles kernels wider than the image.
                let period = 2 * (n - 1);
                i = i.rem_euclid(period);
                (if i >= n { period - i } else { i }) as usize
            }
        }
    }
}

/// Gaussian smoothing parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Smoothing {
    /// Kernel size (odd, >= 1).
    pub size: usize,
    /// Standard deviation in pixels (> 0).
    pub sigma: f32,
    /// Border policy.
    pub border: BorderPolicy,
}

impl Default for Smoothing {
    /// The thesis default: 5×5, σ = 3, reflect-101 borders.
    fn default() -> Self {
        Self { size: 5, sigma: 3.0, border: BorderPolicy::Reflect101 }
    }
}

/// A normalised 1-D Gaussian kernel `g[i] ∝ exp(-(i-r)²/(2σ²))`, `r = size/2`.
///
/// # Panics
/// If `size` is even or `sigma <= 0`.
pub fn gaussian_kernel(size: usize, sigma: f32) -> Vec<f32> {
    assert!(size % 2 == 1, "Gaussian kernel size must be odd");
    assert!(sigma > 0.0, "Gaussian sigma must be positive");
    let r = (size / 2) as f32;
    let g: Vec<f64> =
        (0..size).map(|i| (-((i as f32 - r).powi(2)) as f64 / (2.0 * sigma as f64 * sigma as f64)).exp()).collect();
    let s: f64 = g.iter().sum();
    g.iter().map(|v| (v / s) as f32).collect()
}

/// Separable Gaussian smoothing of `src`: a copy smoothed in place ([`smooth_in_place`]), so
/// one new image is allocated, not two (a fresh megabyte costs more in page faults than the
/// filter itself).
pub fn smooth(src: &Plane, s: &Smoothing) -> Plane {
    let mut out = src.clone();
    smooth_in_place(&mut out, s);
    out
}

/// The two-pass smoothing into new images (rows, then columns); [`smooth_in_place`] is bit for
/// bit the same and runs it on images too small for its ring of rows.
fn smooth_two_pass(src: &Plane, s: &Smoothing) -> Plane {
    let k = gaussian_kernel(s.size, s.sigma);
    let tmp = convolve_rows(src, &k, s.border);
    convolve_cols(&tmp, &k, s.border)
}

/// Separable Gaussian smoothing in place, bit for bit the two-pass filter, with `O(kernel ×
/// width)` scratch instead of a whole second image: each row is filtered from a copy of
/// itself, and each column pass keeps the `r` source rows above the current one in a ring
/// (reflect-101 and replicate borders only ever read rows `y - r ..= y + r`). Images shorter
/// or narrower than the kernel, and kernels of more than [`MAX_IN_PLACE_TAPS`] taps, go
/// through the two-pass filter.
pub fn smooth_in_place(img: &mut Plane, s: &Smoothing) {
    let k = gaussian_kernel(s.size, s.sigma);
    let r = k.len() / 2;
    let (w, h) = (img.width(), img.height());
    if r == 0 {
        return;
    }
    if w <= 2 * r + 1 || h <= 2 * r + 1 || k.len() > MAX_IN_PLACE_TAPS {
        *img = smooth_two_pass(img, s);
        return;
    }
    let border = s.border;
    let data = img.data_mut();
    // Rows: as `convolve_rows`, each from a copy of itself.
    let mut row = vec![0.0f32; w];
    for y in 0..h {
        row.copy_from_slice(&data[y * w..(y + 1) * w]);
        convolve_row(&row, &mut data[y * w..(y + 1) * w], &k, border);
    }
    // Columns: as `convolve_cols`; source rows above y were overwritten, so they come from the
    // ring (row sy lives at slot sy % (r + 1); the slot of y itself is refilled each step).
    let mut ring = vec![0.0f32; (r + 1) * w];
    let mut out = vec![0.0f32; w];
    for y in 0..h {
        let slot = (y % (r + 1)) * w;
        ring[slot..slot + w].copy_from_slice(&data[y * w..(y + 1) * w]);
        let mut rows: [&[f32]; MAX_IN_PLACE_TAPS] = [&[]; MAX_IN_PLACE_TAPS];
        for (i, row) in rows.iter_mut().enumerate().take(k.len()) {
            let sy = border.index(y as isize + i as isize - r as isize, h);
            *row = if sy <= y {
                debug_assert!(y - sy <= r, "the kernel reads only rows y - r ..= y + r");
                let s = (sy % (r + 1)) * w;
                &ring[s..s + w]
            } else {
                &data[sy * w..(sy + 1) * w]
            };
        }
        regtrack_kernels::convolve::correlate_rows(&mut out, &rows[..k.len()], &k);
        data[y * w..(y + 1) * w].copy_from_slice(&out);
    }
}

/// The longest kernel [`smooth_in_place`] filters in place (its per-row list of source rows
/// lives on the stack).
pub const MAX_IN_PLACE_TAPS: usize = 31;

fn convolve_rows(src: &Plane, k: &[f32], border: BorderPolicy) -> Plane {
    let (w, h) = (src.width(), src.height());
    let mut out = vec![0.0f32; w * h];
    let data = src.data();
    for y in 0..h {
        convolve_row(&data[y * w..(y + 1) * w], &mut out[y * w..(y + 1) * w], k, border);
    }
    Plane::from_parts(w, h, out)
}

/// One row convolved with `k` into `out` (same length), borders by `border`: the interior by
/// the SIMD [`correlate`](regtrack_kernels::convolve::correlate) kernel (bit for bit the
/// scalar sum on every path), the `r` pixels at each end through the border policy.
fn convolve_row(row: &[f32], out: &mut [f32], k: &[f32], border: BorderPolicy) {
    let (w, r) = (row.len(), k.len() / 2);
    let border_px = |x: usize| -> f32 {
        let mut acc = 0.0f32;
        for (i, kv) in k.iter().enumerate() {
            acc += kv * row[border.index(x as isize + i as isize - r as isize, w)];
        }
        acc
    };
    if w <= 2 * r {
        out.iter_mut().enumerate().for_each(|(x, o)| *o = border_px(x));
        return;
    }
    regtrack_kernels::convolve::correlate(&mut out[r..w - r], row, k);
    for x in (0..r).chain(w - r..w) {
        out[x] = border_px(x);
    }
}

fn convolve_cols(src: &Plane, k: &[f32], border: BorderPolicy) -> Plane {
    let (w, h) = (src.width(), src.height());
    let r = k.len() / 2;
    let mut out = vec![0.0f32; w * h];
    let data = src.data();
    let mut rows: Vec<&[f32]> = Vec::with_capacity(k.len());
    for y in 0..h {
        rows.clear();
        rows.extend((0..k.len()).map(|i| {
            let sy = border.index(y as isize + i as isize - r as isize, h);
            &data[sy * w..(sy + 1) * w]
        }));
        regtrack_kernels::convolve::correlate_rows(&mut out[y * w..(y + 1) * w], &rows, k);
    }
    Plane::from_parts(w, h, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_place_smoothing_equals_the_two_pass_filter_bit_for_bit() {
        for (w, h) in [(3, 3), (5, 7), (6, 6), (17, 9), (40, 33), (67, 21)] {
            let src = Plane::from_fn(w, h, |x, y| ((x * 37 + y * 101) % 251) as f32 * 0.7 + (x * y) as f32 * 0.01);
            for border in [BorderPolicy::Reflect101, BorderPolicy::Replicate] {
                for (size, sigma) in [(5, 3.0), (3, 0.8), (7, 2.0), (1, 1.0)] {
                    let s = Smoothing { size, sigma, border };
                    let mut p = src.clone();
                    smooth_in_place(&mut p, &s);
                    assert_eq!(p.data(), smooth_two_pass(&src, &s).data(), "{w}x{h} {border:?} {size}");
                }
            }
        }
    }

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        let k = gaussian_kernel(5, 3.0);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k[0], k[4]);
        assert!(k[2] > k[1] && k[1] > k[0]);
    }

    #[test]
    fn border_indices() {
        use BorderPolicy::*;
        assert_eq!([-2, -1, 0, 4, 5, 6].map(|i| Replicate.index(i, 5)), [0, 0, 0, 4, 4, 4]);
        assert_eq!([-2, -1, 0, 4, 5, 6].map(|i| Reflect101.index(i, 5)), [2, 1, 0, 4, 3, 2]);
        assert_eq!(Reflect101.index(-7, 3), 1);
    }

    #[test]
    fn smoothing_preserves_constants_and_matches_direct_2d_convolution() {
        let c = Plane::from_fn(7, 6, |_, _| 42.0);
        for &v in smooth(&c, &Smoothing::default()).data() {
            assert!((v - 42.0).abs() < 1e-4);
        }
        // 9x8: borders only; 45x11: SIMD interiors with a tail on every path.
        for (w, h) in [(9, 8), (45, 11)] {
            let p = Plane::from_fn(w, h, |x, y| ((x * 31 + y * 17) % 23) as f32);
            for border in [BorderPolicy::Replicate, BorderPolicy::Reflect101] {
                let s = Smoothing { border, ..Default::default() };
                let out = smooth(&p, &s);
                let k = gaussian_kernel(5, 3.0);
                for y in 0..h {
                    for x in 0..w {
                        let mut acc = 0.0;
                        for j in 0..5 {
                            for i in 0..5 {
                                let sx = border.index(x as isize + i as isize - 2, w);
                                let sy = border.index(y as isize + j as isize - 2, h);
                                acc += k[i] * k[j] * p.at(sx, sy);
                            }
                        }
                        assert!((out.at(x, y) - acc).abs() < 1e-3, "{w}x{h} ({x},{y}) {border:?}");
                    }
                }
            }
        }
    }
}
