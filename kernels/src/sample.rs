//! Bilinear sampling at sub-pixel points, with an in-image mask (thesis §7.2.1, default
//! interpolation of §8.3).
//!
//! Pixel centres sit at integer coordinates. A point `(x, y)` is **valid** when
//! `0 <= x <= width-1` and `0 <= y <= height-1` (NaN is invalid); its value is
//!
//! ```text
//! x0 = min(floor(x), width-2),  fx = x - x0       (likewise y0, fy)
//! top = I[y0][x0]   + fx (I[y0][x0+1]   - I[y0][x0])
//! bot = I[y0+1][x0] + fx (I[y0+1][x0+1] - I[y0+1][x0])
//! v   = top + fy (bot - top)
//! ```
//!
//! Invalid points get value `0` and mask `0`; valid points get mask `1`. The SIMD version
//! computes indices, weights and masks eight lanes at a time, gathers the four taps, then
//! blends in SIMD. `wide` has no gather: the SSE2 build gathers lane by lane, and a build with
//! AVX2 (x86-64-v3) uses `vgatherdps` through `core::arch`, four per eight samples.
use wide::{f32x8, i32x8};

use crate::{ImageView, LANES};

#[inline(always)]
fn taps_scalar(img: &ImageView, x: f32, y: f32) -> Option<(usize, f32, f32)> {
    let (w, h) = (img.width(), img.height());
    let valid = x >= 0.0 && x <= (w - 1) as f32 && y >= 0.0 && y <= (h - 1) as f32;
    if !valid {
        return None;
    }
    let x0 = x.floor().min((w - 2) as f32);
    let y0 = y.floor().min((h - 2) as f32);
    Some((y0 as usize * img.stride() + x0 as usize, x - x0, y - y0))
}

#[inline(always)]
fn blend_scalar(data: &[f32], idx: usize, stride: usize, fx: f32, fy: f32) -> f32 {
    let (a, b) = (data[idx], data[idx + 1]);
    let (c, d) = (data[idx + stride], data[idx + stride + 1]);
    let top = a + fx * (b - a);
    let bot = c + fx * (d - c);
    top + fy * (bot - top)
}

/// Bilinear sampling of `img` at the points `(xs[k], ys[k])`, scalar reference.
/// Writes the values to `out` and the in-image mask (`1.0`/`0.0`) to `mask`; returns the
/// number of valid points.
///
/// # Panics
/// If `out`, `mask`, `xs` and `ys` do not have the same length.
pub fn sample_bilinear_scalar(out: &mut [f32], mask: &mut [f32], img: &ImageView, xs: &[f32], ys: &[f32]) -> usize {
    let n = xs.len();
    assert!(ys.len() == n && out.len() == n && mask.len() == n, "sample_bilinear: slice lengths differ");
    let mut count = 0;
    for k in 0..n {
        match taps_scalar(img, xs[k], ys[k]) {
            Some((idx, fx, fy)) => {
                out[k] = blend_scalar(img.data(), idx, img.stride(), fx, fy);
                mask[k] = 1.0;
                count += 1;
            }
            None => {
                out[k] = 0.0;
                mask[k] = 0.0;
            }
        }
    }
    count
}

/// Bilinear sampling (SIMD); same contract as [`sample_bilinear_scalar`].
pub fn sample_bilinear(out: &mut [f32], mask: &mut [f32], img: &ImageView, xs: &[f32], ys: &[f32]) -> usize {
    // The SIMD path indexes the image with i32 lanes.
    if crate::FORCE_SCALAR || img.data().len() > i32::MAX as usize {
        return sample_bilinear_scalar(out, mask, img, xs, ys);
    }
    let n = xs.len();
    assert!(ys.len() == n && out.len() == n && mask.len() == n, "sample_bilinear: slice lengths differ");
    let body = n - n % LANES;
    let mut count = 0;
    for k in (0..body).step_by(LANES) {
        let t = Taps::new(img, &xs[k..k + LANES], &ys[k..k + LANES]);
        // SAFETY: the taps were computed from `img` itself.
        out[k..k + LANES].copy_from_slice(unsafe { t.blend(img.data()) }.as_array());
        let m = t.valid.select(f32x8::ONE, f32x8::ZERO);
        count += t.valid.to_bitmask().count_ones() as usize;
        mask[k..k + LANES].copy_from_slice(m.as_array());
    }
    count + sample_bilinear_scalar(&mut out[body..], &mut mask[body..], img, &xs[body..], &ys[body..])
}

/// Bilinear sampling followed by the SSD residual, scalar reference: `out`, `mask` and the
/// count as [`sample_bilinear_scalar`], and `r = mask ⊙ (out − i0)` as
/// [`residual_scalar`](crate::residual::residual_scalar).
///
/// # Panics
/// If the slices do not have the same length.
pub fn sample_residual_scalar(
    out: &mut [f32],
    mask: &mut [f32],
    r: &mut [f32],
    img: &ImageView,
    xs: &[f32],
    ys: &[f32],
    i0: &[f32],
) -> usize {
    let count = sample_bilinear_scalar(out, mask, img, xs, ys);
    crate::residual::residual_scalar(r, out, i0, mask);
    count
}

/// Bilinear sampling followed by the SSD residual (SIMD), in one pass so the residual is
/// formed while the sample is still in a register (ICLK + SSD, 0.2 µs of a 4.7 µs iteration
/// at 50×50 with AVX2); same contract as [`sample_residual_scalar`].
pub fn sample_residual(
    out: &mut [f32],
    mask: &mut [f32],
    r: &mut [f32],
    img: &ImageView,
    xs: &[f32],
    ys: &[f32],
    i0: &[f32],
) -> usize {
    if crate::FORCE_SCALAR || img.data().len() > i32::MAX as usize {
        return sample_residual_scalar(out, mask, r, img, xs, ys, i0);
    }
    let n = xs.len();
    assert!(
        ys.len() == n && out.len() == n && mask.len() == n && r.len() == n && i0.len() == n,
        "sample_residual: slice lengths differ"
    );
    let body = n - n % LANES;
    let mut count = 0;
    for k in (0..body).step_by(LANES) {
        let t = Taps::new(img, &xs[k..k + LANES], &ys[k..k + LANES]);
        // SAFETY: the taps were computed from `img` itself.
        let v = unsafe { t.blend(img.data()) };
        let m = t.valid.select(f32x8::ONE, f32x8::ZERO);
        count += t.valid.to_bitmask().count_ones() as usize;
        let e = m * (v - f32x8::from(&i0[k..k + LANES]));
        out[k..k + LANES].copy_from_slice(v.as_array());
        mask[k..k + LANES].copy_from_slice(m.as_array());
        r[k..k + LANES].copy_from_slice(e.as_array());
    }
    count
        + sample_residual_scalar(
            &mut out[body..],
            &mut mask[body..],
            &mut r[body..],
            img,
            &xs[body..],
            &ys[body..],
            &i0[body..],
        )
}

/// Bilinear sampling of two planes of the same size (the image gradients `∂I/∂x`, `∂I/∂y`)
/// at the same points, scalar reference. Invalid points get `0` in both outputs.
///
/// # Panics
/// If the slices do not have the same length or the two planes differ in size or stride.
pub fn sample_gradient_scalar(
    out_gx: &mut [f32],
    out_gy: &mut [f32],
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) {
    let n = check_gradient_args(out_gx, out_gy, gx, gy, xs, ys);
    for k in 0..n {
        match taps_scalar(gx, xs[k], ys[k]) {
            Some((idx, fx, fy)) => {
                out_gx[k] = blend_scalar(gx.data(), idx, gx.stride(), fx, fy);
                out_gy[k] = blend_scalar(gy.data(), idx, gy.stride(), fx, fy);
            }
            None => {
                out_gx[k] = 0.0;
                out_gy[k] = 0.0;
            }
        }
    }
}

/// Bilinear sampling of two gradient planes (SIMD); same contract as [`sample_gradient_scalar`].
pub fn sample_gradient(out_gx: &mut [f32], out_gy: &mut [f32], gx: &ImageView, gy: &ImageView, xs: &[f32], ys: &[f32]) {
    if crate::FORCE_SCALAR || gx.data().len().max(gy.data().len()) > i32::MAX as usize {
        return sample_gradient_scalar(out_gx, out_gy, gx, gy, xs, ys);
    }
    let n = check_gradient_args(out_gx, out_gy, gx, gy, xs, ys);
    let body = n - n % LANES;
    for k in (0..body).step_by(LANES) {
        let t = Taps::new(gx, &xs[k..k + LANES], &ys[k..k + LANES]);
        // SAFETY: `check_gradient_args` asserted that gx and gy have the same size and stride.
        let (vx, vy) = unsafe { (t.blend(gx.data()), t.blend(gy.data())) };
        out_gx[k..k + LANES].copy_from_slice(vx.as_array());
        out_gy[k..k + LANES].copy_from_slice(vy.as_array());
    }
    sample_gradient_scalar(&mut out_gx[body..], &mut out_gy[body..], gx, gy, &xs[body..], &ys[body..]);
}

fn check_gradient_args(
    out_gx: &[f32],
    out_gy: &[f32],
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) -> usize {
    let n = xs.len();
    assert!(ys.len() == n && out_gx.len() == n && out_gy.len() == n, "sample_gradient: slice lengths differ");
    assert!(
        gx.width() == gy.width() && gx.height() == gy.height() && gx.stride() == gy.stride(),
        "sample_gradient: planes differ in size"
    );
    n
}

/// Indices and weights of eight bilinear samples.
struct Taps {
    /// Index of the top-left tap, per lane (0 for invalid lanes).
    vidx: i32x8,
    stride: usize,
    fx: f32x8,
    fy: f32x8,
    /// All-ones lanes where the point is inside the image.
    valid: f32x8,
}

impl Taps {
    #[inline(always)]
    fn new(img: &ImageView, xs: &[f32], ys: &[f32]) -> Self {
        let zero = f32x8::ZERO;
        let x = f32x8::from(xs);
        let y = f32x8::from(ys);
        let wm1 = f32x8::splat((img.width() - 1) as f32);
        let hm1 = f32x8::splat((img.height() - 1) as f32);
        let valid = x.simd_ge(zero) & x.simd_le(wm1) & y.simd_ge(zero) & y.simd_le(hm1);
        // Invalid (and NaN) lanes become 0, so every lane is in [0, size-1] and truncation is
        // floor. (`f32x8::floor` has no SSE2 instruction; truncation does: cvttps2dq.)
        let xc = valid.select(x, zero);
        let yc = valid.select(y, zero);
        let xi = xc.fast_trunc_int().min(i32x8::splat(img.width() as i32 - 2));
        let yi = yc.fast_trunc_int().min(i32x8::splat(img.height() as i32 - 2));
        let (x0, y0) = (f32x8::from_i32x8(xi), f32x8::from_i32x8(yi));
        let stride = img.stride();
        // ImageView guarantees stride * height fits the data; the gather needs it in i32.
        let vidx = yi * i32x8::splat(stride as i32) + xi;
        Self { vidx, stride, fx: xc - x0, fy: yc - y0, valid }
    }

    /// The eight interpolated values from `data`.
    ///
    /// # Safety
    /// `data` must be the data of an [`ImageView`] with the width, height and stride of the
    /// view given to [`Taps::new`]. The taps are then in bounds by construction, so they are
    /// not checked per chunk: `new` clamps every lane to 0 <= x0 <= width-2 and
    /// 0 <= y0 <= height-2, hence idx + stride + 1 <= (height-1)*stride + width-1, which
    /// `ImageView::new` guarantees is inside `data` (it also guarantees width, height >= 2,
    /// so the clamps are not negative).
    #[inline(always)]
    unsafe fn blend(&self, data: &[f32]) -> f32x8 {
        let s = self.stride;
        debug_assert!((self.vidx.reduce_max().max(0) as usize + s + 1) < data.len());
        let (a, b, c, d) = self.gather(data, s);
        let top = a + self.fx * (b - a);
        let bot = c + self.fx * (d - c);
        let v = top + self.fy * (bot - top);
        self.valid.select(v, f32x8::ZERO)
    }

    /// The four taps; every index + `s + 1` is inside `data` (the contract of `blend`).
    /// Each row's two taps are adjacent: one 8-byte load per pair (`movsd`/`movhpd`), then
    /// de-interleaved with `shufps` (measured 5.25 µs for 2504 samples against 6.4 µs with
    /// four scalar loads per sample).
    #[cfg(all(target_arch = "x86_64", not(target_feature = "avx2")))]
    #[inline(always)]
    fn gather(&self, data: &[f32], s: usize) -> (f32x8, f32x8, f32x8, f32x8) {
        use core::arch::x86_64::{__m128, _mm_castpd_ps, _mm_load_sd, _mm_loadh_pd, _mm_shuffle_ps, _mm_storeu_ps};
        let idx = self.vidx.to_array().map(|i| i as usize);
        let p = data.as_ptr();
        // SAFETY: SSE2 is part of x86_64; every pair read below starts at an index in bounds
        // with its successor (the contract of `blend`), and the loads are unaligned ones.
        unsafe {
            // [v(i), v(i+1), v(j), v(j+1)].
            let pairs = |i: usize, j: usize| -> __m128 {
                let lo = _mm_load_sd(p.add(i).cast::<f64>());
                _mm_castpd_ps(_mm_loadh_pd(lo, p.add(j).cast::<f64>()))
            };
            let row = |off: usize| -> (f32x8, f32x8) {
                let q: [__m128; 4] = core::array::from_fn(|h| pairs(idx[2 * h] + off, idx[2 * h + 1] + off));
                let (mut left, mut right) = ([0.0f32; LANES], [0.0f32; LANES]);
                for h in 0..2 {
                    let (x, y) = (q[2 * h], q[2 * h + 1]);
                    _mm_storeu_ps(left.as_mut_ptr().add(4 * h), _mm_shuffle_ps::<0b10_00_10_00>(x, y));
                    _mm_storeu_ps(right.as_mut_ptr().add(4 * h), _mm_shuffle_ps::<0b11_01_11_01>(x, y));
                }
                (f32x8::from(left), f32x8::from(right))
            };
            let ((a, b), (c, d)) = (row(0), row(s));
            (a, b, c, d)
        }
    }

    /// The four taps, portable version (four scalar loads per sample); every index + `s + 1`
    /// is inside `data` (the contract of `blend`).
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    fn gather(&self, data: &[f32], s: usize) -> (f32x8, f32x8, f32x8, f32x8) {
        let idx = self.vidx.to_array().map(|i| i as usize);
        // SAFETY: every index below is in bounds (the contract of `blend`).
        let g = |off: usize| f32x8::new(core::array::from_fn(|l| unsafe { *data.get_unchecked(idx[l] + off) }));
        (g(0), g(1), g(s), g(s + 1))
    }

    /// The four taps with `vgatherdps`; every index + `s + 1` is inside `data` (the contract
    /// of `blend`), and `data.len()` fits in `i32` (the image was indexed with `i32` lanes above).
    /// (Gathering adjacent tap pairs with 64-bit gathers, half the load µops, measured no faster:
    /// sampling a 50×50 grid over a 256×256 px region of an `f32` image is bound by L1 misses.)
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    #[inline(always)]
    fn gather(&self, data: &[f32], s: usize) -> (f32x8, f32x8, f32x8, f32x8) {
        use core::arch::x86_64::{__m256, __m256i, _mm256_i32gather_ps};
        // SAFETY: avx2 is enabled at compile time (cfg above); `i32x8` and `__m256i`, `f32x8`
        // and `__m256` are both 32-byte plain vectors; every gathered address is an index
        // in bounds by the contract of `blend` plus an offset of at most `s + 1`, inside `data`.
        unsafe {
            let vi: __m256i = core::mem::transmute::<i32x8, __m256i>(self.vidx);
            let p = data.as_ptr();
            let g = |off: usize| core::mem::transmute::<__m256, f32x8>(_mm256_i32gather_ps::<4>(p.add(off), vi));
            (g(0), g(1), g(s), g(s + 1))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    fn image(rng: &mut Rng, h: usize, stride: usize) -> Vec<f32> {
        uniform_vec(rng, stride * h, 0.0, 255.0)
    }

    /// Points spread over the image and a margin around it, plus exact borders and NaN.
    fn points(rng: &mut Rng, n: usize, w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
        let special = [0.0, (w - 1) as f32, -1e-3, (w - 1) as f32 + 1e-3, f32::NAN, 1e30, -1e30, 0.5];
        let mut xs = uniform_vec(rng, n, -3.0, w as f32 + 2.0);
        let mut ys = uniform_vec(rng, n, -3.0, h as f32 + 2.0);
        for k in 0..n {
            if k % 5 == 0 {
                xs[k] = special[k % special.len()];
            }
            if k % 7 == 0 {
                ys[k] = [0.0, (h - 1) as f32, f32::NAN, (h - 1) as f32 + 1e-3][k % 4];
            }
        }
        (xs, ys)
    }

    #[test]
    fn bilinear_matches_scalar_reference() {
        let mut rng = rng(10);
        for &(w, h, stride) in &[(2, 2, 2), (17, 9, 17), (31, 12, 40), (64, 48, 64)] {
            let data = image(&mut rng, h, stride);
            let img = ImageView::new(&data, w, h, stride);
            for &n in TEST_LENGTHS {
                let (xs, ys) = points(&mut rng, n, w, h);
                let (mut a, mut am, mut b, mut bm) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let ca = sample_bilinear(&mut a, &mut am, &img, &xs, &ys);
                let cb = sample_bilinear_scalar(&mut b, &mut bm, &img, &xs, &ys);
                assert_eq!(ca, cb, "valid counts differ");
                assert_eq!(am, bm, "masks differ");
                assert_close_slices(&a, &b, 1e-5, "sample_bilinear");
            }
        }
    }

    #[test]
    fn sample_residual_matches_scalar_reference_and_the_two_kernels() {
        let mut rng = rng(12);
        for &(w, h, stride) in &[(2, 2, 2), (31, 12, 40)] {
            let data = image(&mut rng, h, stride);
            let img = ImageView::new(&data, w, h, stride);
            for &n in TEST_LENGTHS {
                let (xs, ys) = points(&mut rng, n, w, h);
                let i0 = uniform_vec(&mut rng, n, 0.0, 255.0);
                let (mut a, mut am, mut ar) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let (mut b, mut bm, mut br) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let ca = sample_residual(&mut a, &mut am, &mut ar, &img, &xs, &ys, &i0);
                let cb = sample_residual_scalar(&mut b, &mut bm, &mut br, &img, &xs, &ys, &i0);
                assert_eq!(ca, cb, "valid counts differ");
                assert_eq!(am, bm, "masks differ");
                assert_close_slices(&a, &b, 1e-5, "sample_residual values");
                assert_close_slices(&ar, &br, 1e-3, "sample_residual residuals");
                // The same as the two kernels in turn.
                let (mut c, mut cm, mut cr) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                assert_eq!(sample_bilinear(&mut c, &mut cm, &img, &xs, &ys), ca);
                crate::residual::residual(&mut cr, &c, &i0, &cm);
                assert_eq!((a.clone(), am.clone(), ar.clone()), (c, cm, cr), "fused and unfused SIMD differ");
            }
        }
    }

    #[test]
    fn gradient_matches_scalar_reference() {
        let mut rng = rng(11);
        let (w, h) = (23, 19);
        let gx = image(&mut rng, h, w);
        let gy = image(&mut rng, h, w);
        let (vx, vy) = (ImageView::new(&gx, w, h, w), ImageView::new(&gy, w, h, w));
        for &n in TEST_LENGTHS {
            let (xs, ys) = points(&mut rng, n, w, h);
            let (mut a, mut b, mut c, mut d) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
            sample_gradient(&mut a, &mut b, &vx, &vy, &xs, &ys);
            sample_gradient_scalar(&mut c, &mut d, &vx, &vy, &xs, &ys);
            assert_close_slices(&a, &c, 1e-5, "sample_gradient x");
            assert_close_slices(&b, &d, 1e-5, "sample_gradient y");
        }
    }

    #[test]
    fn reference_interpolates_a_plane_exactly_and_masks_outside() {
        // I(x, y) = 2x + 3y + 1 is reproduced exactly by bilinear interpolation.
        let (w, h) = (6, 5);
        let data: Vec<f32> = (0..w * h).map(|i| 2.0 * (i % w) as f32 + 3.0 * (i / w) as f32 + 1.0).collect();
        let img = ImageView::new(&data, w, h, w);
        let xs = [0.0, 5.0, 2.25, 4.999, 5.001, -0.001];
        let ys = [0.0, 4.0, 3.5, 0.0, 1.0, 1.0];
        let (mut v, mut m) = ([0.0; 6], [0.0; 6]);
        let count = sample_bilinear_scalar(&mut v, &mut m, &img, &xs, &ys);
        assert_eq!(count, 4);
        assert_eq!(m, [1.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
        for k in 0..4 {
            assert!((v[k] - (2.0 * xs[k] + 3.0 * ys[k] + 1.0)).abs() < 1e-4, "point {k}: {}", v[k]);
        }
        assert_eq!(&v[4..], &[0.0, 0.0]);
    }
}
